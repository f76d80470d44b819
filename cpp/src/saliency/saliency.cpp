// Saliency model (Itti et al. 1998 + the disparity feature of seed §3.3 + the weighting of
// seed §2.2): the entry points of camproj/saliency.hpp; the math is documented step by step
// there.
//
// Layout of the work: level 0 is never stored; its rows are turned into features and
// filtered horizontally on the fly into a five-row ring, from which the level-1 rows are
// filtered vertically (saliency/pyramid.cpp). Levels 1..8, the Gabor responses and the
// level-2 feature maps live in a per-thread workspace that is reused from call to call. N(.)
// collects its local-maximum candidates while a level-2 feature map is being written, row by
// row (saliency/normalize.cpp). The row kernels and their ISA dispatch are in
// saliency/kernels.cpp.
#include <algorithm>
#include <array>
#include <cfloat>
#include <cstddef>
#include <cstring>
#include <string>

#include "saliency/internal.hpp"

namespace camproj::saliency::detail {

Workspace& workspace() {
  thread_local Workspace ws;
  return ws;
}

}  // namespace camproj::saliency::detail

namespace camproj::saliency {

using namespace detail;

namespace {

float checked_tau(double tau) {
  if (!(tau >= 0.0 && static_cast<float>(tau) < 1.f)) {
    fail("weight_tau: must be in [0, 1), got " + std::to_string(tau));
  }
  return static_cast<float>(tau);
}

}  // namespace

void saliency(const ConstU8Map& rgb, const ConstFMap& disparity, double weight_tau,
              FMap saliency_out, FMap conspicuity_out, std::array<float, kFeatures>& weights_out) {
  const Eigen::Index H = rgb.rows();
  if (rgb.cols() % 3 != 0) fail("rgb: expected H x 3W interleaved RGB rows");
  const Eigen::Index W = rgb.cols() / 3;
  if (disparity.rows() != H || disparity.cols() != W) {
    fail("disparity: shape (" + std::to_string(disparity.rows()) + ", " +
         std::to_string(disparity.cols()) + ") must be (H, W) of rgb's (" + std::to_string(H) +
         ", " + std::to_string(W) + ", 3)");
  }
  if (H % 4 != 0 || W % 4 != 0 || H < kMinSize || W < kMinSize) {
    fail("rgb: height and width must be multiples of 4 and >= " + std::to_string(kMinSize) +
         ", got " + std::to_string(H) + "x" + std::to_string(W));
  }
  const float tau = checked_tau(weight_tau);
  const int h2 = static_cast<int>(H / 4), w2 = static_cast<int>(W / 4);
  if (saliency_out.rows() != h2 || saliency_out.cols() != w2 ||
      conspicuity_out.rows() != kFeatures * h2 || conspicuity_out.cols() != w2) {
    fail("saliency: output maps must be (H/4, W/4) and (4 H/4, W/4)");
  }
  const Kernels& k = kernels();
  Workspace& ws = workspace();

  // Steps 1-2: features and pyramids.
  const int smax = k.max_rgb_sum(rgb.data(), static_cast<std::size_t>(H * W));
  // D = valid disparity * float(1 / max): [0, 1], the scale of I (as scale_to_unit below).
  const float dmax = max_disparity(disparity.data(), static_cast<std::size_t>(H * W));
  const float dscale = dmax > 0.f ? static_cast<float>(1.0 / static_cast<double>(dmax)) : 0.f;
  level0_to_level1(k, rgb, disparity, smax, dscale, ws);
  for (int l = 2; l < kLevels; ++l) {
    for (int m = 0; m < kLevel0Maps; ++m) pyr_down(k, ws.pyr[m][l - 1], ws.pyr[m][l], ws);
  }

  // Step 3: opponency and orientation per level.
  for (int l = kOutputLevel; l < kLevels; ++l) {
    const int h = ws.pyr[0][l].h, w = ws.pyr[0][l].w;
    ws.rg[l].shape(h, w);
    ws.by[l].shape(h, w);
    k.opponents(ws.pyr[1][l].v.data(), ws.pyr[2][l].v.data(), ws.pyr[3][l].v.data(),
                ws.pyr[4][l].v.data(), h * w, ws.rg[l].v.data(), ws.by[l].v.data());
    orientation_level(k, ws.pyr[0][l], l, ws);
  }

  // Steps 4-5: centre-surround feature maps, N(.), conspicuity maps.
  ws.fm.shape(h2, w2);
  for (PaddedMap& a : ws.acc) {
    a.shape(h2, w2);
    for (int y = 0; y < h2; ++y) std::fill(a.row(y), a.row(y) + w2, 0.f);
  }
  struct Channel {
    const Plane* levels;
    Combine mode;
    int feature;
  };
  const Channel channels[] = {
      {ws.pyr[0], Combine::kDiff, 0}, {ws.rg, Combine::kDiff, 1},
      {ws.by, Combine::kDiff, 1},     {ws.ori[0], Combine::kDiff, 2},
      {ws.ori[1], Combine::kDiff, 2}, {ws.ori[2], Combine::kDiff, 2},
      {ws.ori[3], Combine::kDiff, 2}, {ws.pyr[kDisparityMap], Combine::kDiff, 3},
  };
  const int n_fm = (h2 + 2) * ws.fm.stride;  // axpy runs over the whole padded buffers
  for (const Channel& ch : channels) {
    for (int j = 0; j < kPairs; ++j) {
      const Plane& C = ch.levels[kPairC[j]];
      const Plane& S = ch.levels[kPairS[j]];
      CandidateScan scan(k, ws.fm, ws);
      if (kPairC[j] == kOutputLevel) {
        resize_into(k, ch.mode, S.row(0), S.h, S.w, S.stride, C.row(0), C.stride, ws.fm.row(0), C.h,
                    C.w, ws.fm.stride, ws, &scan);
      } else {
        ws.tmp2.shape(C.h, C.w);
        resize_into(k, ch.mode, S.row(0), S.h, S.w, S.stride, C.row(0), C.stride, ws.tmp2.row(0),
                    C.h, C.w, ws.tmp2.stride, ws, nullptr);
        resize_into(k, Combine::kNone, ws.tmp2.row(0), C.h, C.w, ws.tmp2.stride, nullptr, 0,
                    ws.fm.row(0), h2, w2, ws.fm.stride, ws, &scan);
      }
      const float factor = normalization_factor(ws.fm, kFeatureFloor, ws.cand.data(), ws.ncand);
      // (the borders of acc only grow more negative, which is all N(.) needs of them)
      if (factor > 0.f) k.axpy(ws.acc[ch.feature].v.data(), ws.fm.v.data(), factor, n_fm);
    }
  }

  float cmax[kFeatures];
  for (int f = 0; f < kFeatures; ++f) {
    // Conspicuity maps are only brought to one scale, [0, 1] (seed 2.2: "a normalization
    // step ... to convert all feature maps to the same scale"); how much each counts is
    // the information-theoretic weight's job. Itti's peak-promoting N(.) here would
    // suppress a map with several objects of similar strength, the disparity map first.
    float amax = 0.f;
    (void)normalization_factor(k, ws.acc[f], 0.f, ws, &amax);
    const float factor = amax > 0.f ? static_cast<float>(1.0 / static_cast<double>(amax)) : 0.f;
    cmax[f] = amax * factor;  // = max(acc * factor): rounding is monotone
    for (int y = 0; y < h2; ++y) {
      k.scale(ws.acc[f].row(y), factor, false, w2,
              conspicuity_out.data() + (static_cast<std::ptrdiff_t>(f) * h2 + y) * w2);
    }
  }

  // Step 6: weights and the saliency map.
  const std::size_t n2 = static_cast<std::size_t>(h2) * w2;
  for (int f = 0; f < kFeatures; ++f) {
    weights_out[f] = weight_of(conspicuity_out.data() + f * n2, n2, tau, cmax[f]);
  }
  float* S = saliency_out.data();
  k.weighted_sum(conspicuity_out.data(), weights_out.data(), static_cast<int>(n2), S);
  const float smx = max_of(S, static_cast<int>(n2));
  if (smx > 0.f) k.scale(S, smx, true, static_cast<int>(n2), S);
}

void normalize_map(const ConstFMap& m, float floor, FMap out) {
  if (out.rows() != m.rows() || out.cols() != m.cols()) fail("out: must have the shape of map");
  if (!(floor >= 0.f && floor <= FLT_MAX)) fail("floor: must be finite and >= 0");
  if (m.rows() == 0 || m.cols() == 0) return;
  for (Eigen::Index i = 0; i < m.size(); ++i) {
    if (!(m.data()[i] >= 0.f && m.data()[i] <= FLT_MAX)) {
      fail("map: values must be finite and >= 0");
    }
  }
  const Kernels& k = kernels();
  PaddedMap p;
  const int h = static_cast<int>(m.rows()), w = static_cast<int>(m.cols());
  p.shape(h, w);
  for (int y = 0; y < h; ++y) {
    std::memcpy(p.row(y), m.data() + static_cast<std::ptrdiff_t>(y) * w,
                sizeof(float) * static_cast<std::size_t>(w));
  }
  const float factor = normalization_factor(k, p, floor, workspace());
  for (int y = 0; y < h; ++y) {
    k.scale(p.row(y), factor, false, w, out.data() + static_cast<std::ptrdiff_t>(y) * w);
  }
}

float feature_weight(const ConstFMap& m, double tau) {
  const float t = checked_tau(tau);
  const std::size_t n = static_cast<std::size_t>(m.size());
  if (n == 0) return 0.f;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(m.data()[i] >= 0.f && m.data()[i] <= FLT_MAX)) {
      fail("map: values must be finite and >= 0");
    }
  }
  return weight_of(m.data(), n, t, max_of(m.data(), static_cast<int>(n)));
}

}  // namespace camproj::saliency
