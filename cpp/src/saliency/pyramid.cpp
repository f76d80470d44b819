// Saliency steps 1-3 (camproj/saliency.hpp): level-0 features (seed §3.3 adds the
// disparity to Itti et al.'s colour and intensity), the Gaussian pyramids (pyrDown), the
// opponency and Gabor orientation maps.
//
// Level 0 is never stored: its rows are turned into features and filtered horizontally on
// the fly into a five-row ring, from which the level-1 rows are filtered vertically.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <vector>

#include "saliency/internal.hpp"

namespace camproj::saliency::detail {

namespace {

/// The 1-D Gabor factors of step 3, computed once in double and stored as float.
struct Gabor {
  float g[kTaps], h0[kTaps], gc[kTaps], gs[kTaps];
  float kappa45;
  Gabor() {
    double gd[kTaps], xs[kTaps];
    double total = 0.0;
    for (int j = 0; j < kTaps; ++j) {
      xs[j] = static_cast<double>(j - kGaborRadius);
      gd[j] = std::exp(-(xs[j] * xs[j]) / (2.0 * kGaborSigma * kGaborSigma));
      total = total + gd[j];
    }
    for (int j = 0; j < kTaps; ++j) gd[j] = gd[j] / total;
    const double pi = 3.141592653589793;
    const double k = 2.0 * pi / kGaborLambda;
    double kappa0 = 0.0;
    for (int j = 0; j < kTaps; ++j) kappa0 = kappa0 + gd[j] * std::cos(k * xs[j]);
    const double a = k / std::sqrt(2.0);
    double sc = 0.0, ss = 0.0;
    for (int j = 0; j < kTaps; ++j) {
      const double c = gd[j] * std::cos(a * xs[j]);
      const double s = gd[j] * std::sin(a * xs[j]);
      g[j] = static_cast<float>(gd[j]);
      h0[j] = static_cast<float>(gd[j] * (std::cos(k * xs[j]) - kappa0));
      gc[j] = static_cast<float>(c);
      gs[j] = static_cast<float>(s);
      sc = sc + c;
      ss = ss + s;
    }
    kappa45 = static_cast<float>(sc * sc - ss * ss);
  }
};

const Gabor& gabor() {
  static const Gabor kernels;
  return kernels;
}

/// 9-tap horizontal correlation with reflect-101 borders.
void hconv9(const Kernels& k, const Plane& src, const float* taps, Plane& dst, Workspace& ws) {
  const int h = src.h, w = src.w;
  const int np = w + 2 * kGaborRadius;
  ws.pad.resize(static_cast<std::size_t>(np));
  float* p = ws.pad.data();
  dst.shape(h, w);
  const float* s[kTaps];
  for (int j = 0; j < kTaps; ++j) s[j] = p + j;
  for (int y = 0; y < h; ++y) {
    pad_row(src.row(y), w, kGaborRadius, np, p);
    k.fir9(s, taps, w, false, dst.row(y));
  }
}

/// 9-tap vertical correlation with reflect-101 borders; |.| of the result when take_abs.
void vconv9(const Kernels& k, const Plane& src, const float* taps, bool take_abs, Plane& dst) {
  const int h = src.h, w = src.w;
  dst.shape(h, w);
  for (int y = 0; y < h; ++y) {
    const float* s[kTaps];
    for (int j = 0; j < kTaps; ++j) s[j] = src.row(reflect101(y - kGaborRadius + j, h));
    k.fir9(s, taps, w, take_abs, dst.row(y));
  }
}

}  // namespace

// ------------------------------------------------------------------------------- pyramids

/// One pyramid step, src -> dst (step 2).
void pyr_down(const Kernels& k, const Plane& src, Plane& dst, Workspace& ws) {
  const int hs = src.h, wsrc = src.w;
  const int hd = (hs + 1) / 2, wd = (wsrc + 1) / 2;
  const int np = 2 * wd + 3;
  ws.pad.resize(static_cast<std::size_t>(np) + 1);
  ws.tmp.shape(hs, wd);
  float* p = ws.pad.data();
  p[np] = 0.f;
  for (int y = 0; y < hs; ++y) {
    pad_row(src.row(y), wsrc, 2, np, p);
    k.pyr_row(p, wd, ws.tmp.row(y));
  }
  dst.shape(hd, wd);
  for (int y = 0; y < hd; ++y) {
    const float* r[5];
    for (int j = 0; j < 5; ++j) r[j] = ws.tmp.row(reflect101(2 * y - 2 + j, hs));
    k.pyr_col(r, wd, dst.row(y));
  }
}

/// Level 0 -> level 1 of I, R, G, B, Y and the disparity, steps 1 + 2.
void level0_to_level1(const Kernels& k, const ConstU8Map& rgb, const ConstFMap& disparity, int smax,
                      float dscale, Workspace& ws) {
  const int H = static_cast<int>(rgb.rows());
  const int W = static_cast<int>(disparity.cols());
  const int h1 = H / 2, w1 = W / 2;
  const int pw = W + 4;  // a padded feature row: p[j] = f[j - 2], 2 w1 + 4 = W + 4 floats
  ws.feat.resize(static_cast<std::size_t>(kLevel0Maps) * pw);
  ws.ring.resize(static_cast<std::size_t>(5) * kLevel0Maps * w1);
  int tag[5] = {-1, -1, -1, -1, -1};
  for (int m = 0; m < kLevel0Maps; ++m) ws.pyr[m][1].shape(h1, w1);
  float* rows_out[kLevel0Maps];
  for (int m = 0; m < kLevel0Maps; ++m) rows_out[m] = ws.feat.data() + m * pw + 2;
  const float smax_f = static_cast<float>(smax);

  auto ring_row = [&](int map, int r) {
    return ws.ring.data() + (static_cast<std::size_t>(r % 5) * kLevel0Maps + map) * w1;
  };
  auto filtered_row = [&](int r) {  // features of level-0 row r, filtered horizontally
    if (tag[r % 5] == r) return;
    tag[r % 5] = r;
    k.features_row(rgb.data() + static_cast<std::ptrdiff_t>(r) * 3 * W,
                   disparity.data() + static_cast<std::ptrdiff_t>(r) * W, W, smax_f, dscale,
                   rows_out);
    for (int m = 0; m < kLevel0Maps; ++m) {
      float* p = rows_out[m] - 2;
      p[0] = p[4];  // reflect-101: f[-2] = f[2], f[-1] = f[1], f[W] = f[W-2], f[W+1] = f[W-3]
      p[1] = p[3];
      p[W + 2] = p[W];
      p[W + 3] = p[W - 1];
      k.pyr_row(p, w1, ring_row(m, r));
    }
  };

  for (int y = 0; y < h1; ++y) {
    int rows[5];
    for (int j = 0; j < 5; ++j) {
      rows[j] = reflect101(2 * y - 2 + j, H);
      filtered_row(rows[j]);
    }
    for (int m = 0; m < kLevel0Maps; ++m) {
      Plane& out = ws.pyr[m][1];
      const float* r[5];
      for (int j = 0; j < 5; ++j) r[j] = ring_row(m, rows[j]);
      k.pyr_col(r, w1, out.row(y));
    }
  }
}

// ----------------------------------------------------------------------------- orientation

/// The four orientation maps of one intensity level (step 3).
void orientation_level(const Kernels& k, const Plane& I, int level, Workspace& ws) {
  const Gabor& gk = gabor();
  hconv9(k, I, gk.g, ws.hg, ws);
  hconv9(k, I, gk.h0, ws.hh, ws);
  hconv9(k, I, gk.gc, ws.hc, ws);
  hconv9(k, I, gk.gs, ws.hs, ws);
  vconv9(k, ws.hh, gk.g, true, ws.ori[0][level]);
  vconv9(k, ws.hg, gk.h0, true, ws.ori[2][level]);
  vconv9(k, ws.hc, gk.gc, false, ws.cc);
  vconv9(k, ws.hs, gk.gs, false, ws.ss);
  vconv9(k, ws.hg, gk.g, false, ws.gg);
  Plane& o45 = ws.ori[1][level];
  Plane& o135 = ws.ori[3][level];
  o45.shape(I.h, I.w);
  o135.shape(I.h, I.w);
  k.diagonals(ws.cc.v.data(), ws.ss.v.data(), ws.gg.v.data(), gk.kappa45, I.h * I.w, o45.v.data(),
              o135.v.data());
}

}  // namespace camproj::saliency::detail
