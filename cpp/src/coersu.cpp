// COERSU's region-edge segmentation, edge-mismatch error and region moments; the method
// and its exact arithmetic are documented in camproj/coersu.hpp.
#include "camproj/coersu.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace camproj::coersu {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

using Index = std::ptrdiff_t;

/// A float image of c channels, interleaved, h x w.
struct Img {
  Index h = 0, w = 0, c = 0;
  std::vector<float> v;
  float& at(Index y, Index x, Index k) { return v[static_cast<std::size_t>((y * w + x) * c + k)]; }
  float at(Index y, Index x, Index k) const {
    return v[static_cast<std::size_t>((y * w + x) * c + k)];
  }
};

Img zoom_out(const ConstU8Map& rgb, int zoom) {
  Img out;
  out.h = rgb.rows() / zoom;
  out.w = rgb.cols() / 3 / zoom;
  out.c = 3;
  out.v.assign(static_cast<std::size_t>(out.h * out.w * 3), 0.0f);
  const float den = static_cast<float>(zoom * zoom);
  for (Index y = 0; y < out.h; ++y) {
    for (Index x = 0; x < out.w; ++x) {
      for (Index k = 0; k < 3; ++k) {
        int s = 0;
        for (int dy = 0; dy < zoom; ++dy) {
          for (int dx = 0; dx < zoom; ++dx) {
            s += rgb(y * zoom + dy, (x * zoom + dx) * 3 + k);
          }
        }
        out.at(y, x, k) = static_cast<float>(s) / den;
      }
    }
  }
  return out;
}

void gaussian(Img& img, double sigma) {
  if (sigma <= 0.0) return;
  const int r = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> kd(static_cast<std::size_t>(2 * r + 1));
  double sum = 0.0;
  for (int i = -r; i <= r; ++i) {
    kd[static_cast<std::size_t>(i + r)] = std::exp(-(i * i) / (2.0 * sigma * sigma));
    sum += kd[static_cast<std::size_t>(i + r)];
  }
  std::vector<float> k(kd.size());
  for (std::size_t i = 0; i < kd.size(); ++i) k[i] = static_cast<float>(kd[i] / sum);
  const Index h = img.h, w = img.w, C = img.c, row = w * C;
  // Each output value is acc = 0; acc += k_i * v_i in tap order, as in the twin: the loops
  // run tap-outer, pixel-inner over padded rows so that the pixel loop vectorises.
  std::vector<float> tmp(img.v.size()), pad(static_cast<std::size_t>((w + 2 * r) * C)),
      acc(static_cast<std::size_t>(row));
  for (Index y = 0; y < h; ++y) {
    const float* src = img.v.data() + y * row;
    for (Index x = -r; x < w + r; ++x) {
      const Index xx = std::clamp<Index>(x, 0, w - 1);
      for (Index c = 0; c < C; ++c)
        pad[static_cast<std::size_t>((x + r) * C + c)] = src[xx * C + c];
    }
    std::fill(acc.begin(), acc.end(), 0.0f);
    for (int i = 0; i <= 2 * r; ++i) {
      const float ki = k[static_cast<std::size_t>(i)];
      const float* s = pad.data() + i * C;
      for (Index j = 0; j < row; ++j) acc[static_cast<std::size_t>(j)] += ki * s[j];
    }
    std::copy(acc.begin(), acc.end(), tmp.begin() + y * row);
  }
  for (Index y = 0; y < h; ++y) {
    std::fill(acc.begin(), acc.end(), 0.0f);
    for (int i = -r; i <= r; ++i) {
      const float ki = k[static_cast<std::size_t>(i + r)];
      const float* s = tmp.data() + std::clamp<Index>(y + i, 0, h - 1) * row;
      for (Index j = 0; j < row; ++j) acc[static_cast<std::size_t>(j)] += ki * s[j];
    }
    std::copy(acc.begin(), acc.end(), img.v.begin() + y * row);
  }
}

std::vector<float> sobel_g2(const Img& I) {
  const Index h = I.h, w = I.w, C = I.c, prow = (w + 2) * C;
  // the image padded by one replicated pixel on every side
  std::vector<float> P(static_cast<std::size_t>((h + 2) * prow));
  for (Index y = -1; y <= h; ++y) {
    const Index yy = std::clamp<Index>(y, 0, h - 1);
    for (Index x = -1; x <= w; ++x) {
      const Index xx = std::clamp<Index>(x, 0, w - 1);
      for (Index c = 0; c < C; ++c) {
        P[static_cast<std::size_t>((y + 1) * prow + (x + 1) * C + c)] = I.at(yy, xx, c);
      }
    }
  }
  std::vector<float> g2(static_cast<std::size_t>(h * w), 0.0f);
  for (Index y = 0; y < h; ++y) {
    const float* up = P.data() + y * prow;
    const float* mid = up + prow;
    const float* dn = mid + prow;
    for (Index x = 0; x < w; ++x) {
      const Index l = x * C, m = (x + 1) * C, rr = (x + 2) * C;
      float acc = 0.0f;
      for (Index c = 0; c < C; ++c) {
        const float gx = (up[rr + c] + 2.0f * mid[rr + c] + dn[rr + c]) -
                         (up[l + c] + 2.0f * mid[l + c] + dn[l + c]);
        const float gy = (dn[l + c] + 2.0f * dn[m + c] + dn[rr + c]) -
                         (up[l + c] + 2.0f * up[m + c] + up[rr + c]);
        acc += gx * gx;
        acc += gy * gy;
      }
      g2[static_cast<std::size_t>(y * w + x)] = acc;
    }
  }
  return g2;
}

/// Hysteresis: weak pixels 8-connected through weak pixels to a strong one.
std::vector<std::uint8_t> hysteresis(const std::vector<float>& g2, Index h, Index w, float low2,
                                     float high2) {
  const std::size_t N = g2.size();
  std::vector<std::uint8_t> edge(N, 0);
  std::vector<Index> stack;
  for (std::size_t i = 0; i < N; ++i) {
    if (g2[i] > high2 && !edge[i]) {
      edge[i] = 1;
      stack.push_back(static_cast<Index>(i));
      while (!stack.empty()) {
        const Index p = stack.back();
        stack.pop_back();
        const Index py = p / w, px = p % w;
        for (Index dy = -1; dy <= 1; ++dy) {
          for (Index dx = -1; dx <= 1; ++dx) {
            const Index yy = py + dy, xx = px + dx;
            if (yy < 0 || yy >= h || xx < 0 || xx >= w) continue;
            const std::size_t q = static_cast<std::size_t>(yy * w + xx);
            if (!edge[q] && g2[q] > low2) {
              edge[q] = 1;
              stack.push_back(static_cast<Index>(q));
            }
          }
        }
      }
    }
  }
  return edge;
}

/// 8-connected components of mask (non-zero), numbered 1.. in raster order of their first
/// pixel; returns the count, fills lab (0 off the mask) and the sizes (index = label).
int components8(const std::vector<std::uint8_t>& mask, Index h, Index w, std::vector<int>& lab,
                std::vector<Index>& size) {
  lab.assign(mask.size(), 0);
  size.assign(1, 0);
  std::vector<Index> stack;
  int n = 0;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i] || lab[i]) continue;
    ++n;
    Index count = 0;
    lab[i] = n;
    stack.push_back(static_cast<Index>(i));
    while (!stack.empty()) {
      const Index p = stack.back();
      stack.pop_back();
      ++count;
      const Index py = p / w, px = p % w;
      for (Index dy = -1; dy <= 1; ++dy) {
        for (Index dx = -1; dx <= 1; ++dx) {
          const Index yy = py + dy, xx = px + dx;
          if (yy < 0 || yy >= h || xx < 0 || xx >= w) continue;
          const std::size_t q = static_cast<std::size_t>(yy * w + xx);
          if (mask[q] && !lab[q]) {
            lab[q] = n;
            stack.push_back(static_cast<Index>(q));
          }
        }
      }
    }
    size.push_back(count);
  }
  return n;
}

void check_params(const SegmentParams& p) {
  auto finite_nonneg = [](double v, const char* name) {
    // 1e9: its square (the hysteresis thresholds) and the value itself cast to float exactly
    if (!std::isfinite(v) || v < 0.0 || v > 1e9) {
      fail(std::string(name) + ": must be finite and in [0, 1e9], got " + std::to_string(v));
    }
  };
  if (p.zoom < 1 || p.zoom > 8) fail("zoom: must be in 1..8, got " + std::to_string(p.zoom));
  finite_nonneg(p.sigma_px, "sigma_px");
  if (p.sigma_px > 10.0) fail("sigma_px: must be <= 10, got " + std::to_string(p.sigma_px));
  finite_nonneg(p.edge_low, "edge_low");
  finite_nonneg(p.edge_high, "edge_high");
  finite_nonneg(p.color_tol, "color_tol");
  if (p.min_area_px < 1) fail("min_area_px: must be >= 1, got " + std::to_string(p.min_area_px));
  finite_nonneg(p.bg_tol, "bg_tol");
  if (!std::isfinite(p.sat_gate) || p.sat_gate < 0.0 || p.sat_gate > 1.0) {
    fail("sat_gate: must be in [0, 1], got " + std::to_string(p.sat_gate));
  }
  if (p.grow_px < 0 || p.grow_px > 32) {
    fail("grow_px: must be in 0..32, got " + std::to_string(p.grow_px));
  }
}

}  // namespace

int segment(const ConstU8Map& rgb, const SegmentParams& p, I32Map labels, U8Map edges) {
  check_params(p);
  const Index H = rgb.rows(), W = rgb.cols() / 3;
  if (rgb.cols() % 3 != 0) fail("rgb: expected H x 3W interleaved colour");
  if (labels.rows() != H || labels.cols() != W || edges.rows() != H || edges.cols() != W) {
    fail("labels/edges: must be H x W like rgb");
  }
  if (H < p.zoom || W < p.zoom) fail("rgb: smaller than one zoom x zoom block");
  Img I = zoom_out(rgb, p.zoom);
  gaussian(I, p.sigma_px);
  const Index h = I.h, w = I.w;
  const std::size_t N = static_cast<std::size_t>(h * w);
  const double lo = std::min(p.edge_low, p.edge_high);
  const std::vector<std::uint8_t> E = hysteresis(sobel_g2(I), h, w, static_cast<float>(lo * lo),
                                                 static_cast<float>(p.edge_high * p.edge_high));

  // 5. region growing over the non-edge pixels (4-neighbours, colour step <= color_tol)
  const float tol = static_cast<float>(p.color_tol);
  auto joins = [&](Index a, Index b) {
    for (Index c = 0; c < 3; ++c) {
      if (std::fabs(I.v[static_cast<std::size_t>(a * 3 + c)] -
                    I.v[static_cast<std::size_t>(b * 3 + c)]) > tol) {
        return false;
      }
    }
    return true;
  };
  std::vector<int> region(N, 0);
  std::vector<Index> rsize(1, 0);
  std::vector<double> rsum(3, 0.0);  // per region (index = label) R, G, B sums
  std::vector<Index> stack;
  int nr = 0;
  for (std::size_t i = 0; i < N; ++i) {
    if (E[i] || region[i]) continue;
    ++nr;
    region[i] = nr;
    stack.push_back(static_cast<Index>(i));
    Index count = 0;
    while (!stack.empty()) {
      const Index q = stack.back();
      stack.pop_back();
      ++count;
      const Index qy = q / w, qx = q % w;
      const Index nb[4][2] = {{qy, qx + 1}, {qy + 1, qx}, {qy, qx - 1}, {qy - 1, qx}};
      for (const auto& yx : nb) {
        if (yx[0] < 0 || yx[0] >= h || yx[1] < 0 || yx[1] >= w) continue;
        const Index r = yx[0] * w + yx[1];
        const std::size_t rs = static_cast<std::size_t>(r);
        if (!E[rs] && !region[rs] && joins(q, r)) {
          region[rs] = nr;
          stack.push_back(r);
        }
      }
    }
    rsize.push_back(count);
  }
  rsum.assign(static_cast<std::size_t>(3 * (nr + 1)), 0.0);
  for (std::size_t i = 0; i < N; ++i) {  // raster-order sums, as the twin's bincount
    if (!region[i]) continue;
    for (std::size_t c = 0; c < 3; ++c) {
      rsum[static_cast<std::size_t>(region[i]) * 3 + c] += static_cast<double>(I.v[i * 3 + c]);
    }
  }

  // 6. the background colour: lower median of the outermost ring, per channel
  std::vector<Index> ring;
  for (Index y = 0; y < h; ++y) {
    for (Index x = 0; x < w; ++x) {
      if (y == 0 || y == h - 1 || x == 0 || x == w - 1) ring.push_back(y * w + x);
    }
  }
  double bref[3];
  for (Index c = 0; c < 3; ++c) {
    std::vector<float> vals;
    vals.reserve(ring.size());
    for (Index q : ring) vals.push_back(I.v[static_cast<std::size_t>(q * 3 + c)]);
    const std::size_t mid = (vals.size() - 1) / 2;
    std::nth_element(vals.begin(), vals.begin() + static_cast<Index>(mid), vals.end());
    bref[c] = static_cast<double>(vals[mid]);
  }
  // per region: 0 undecided (small), 1 background, 2 object seed
  std::vector<std::uint8_t> kind(static_cast<std::size_t>(nr + 1), 0);
  for (int r = 1; r <= nr; ++r) {
    const Index a = rsize[static_cast<std::size_t>(r)];
    if (a < p.min_area_px) continue;
    double mean[3], d2 = 0.0;
    for (std::size_t c = 0; c < 3; ++c) {
      mean[c] = rsum[static_cast<std::size_t>(r) * 3 + c] / static_cast<double>(a);
      d2 += (mean[c] - bref[c]) * (mean[c] - bref[c]);
    }
    const double mx = std::max({mean[0], mean[1], mean[2]});
    const double mn = std::min({mean[0], mean[1], mean[2]});
    const double sat = mx > 0.0 ? (mx - mn) / mx : 0.0;
    const bool background = std::sqrt(d2) <= p.bg_tol && sat < p.sat_gate;
    kind[static_cast<std::size_t>(r)] = background ? 1 : 2;
  }

  // 7. edge absorption: geodesic dilation of the object seeds into undecided pixels
  std::vector<std::uint8_t> obj(N, 0), undecided(N, 0);
  for (std::size_t i = 0; i < N; ++i) {
    const std::uint8_t k = E[i] ? 0 : kind[static_cast<std::size_t>(region[i])];
    obj[i] = k == 2;
    undecided[i] = k == 0;
  }
  // one step: every undecided pixel with an 8-neighbour in m joins m; false if none did
  auto grow_once = [&](std::vector<std::uint8_t>& m) {
    std::vector<std::uint8_t> next = m;
    bool changed = false;
    for (Index y = 0; y < h; ++y) {
      for (Index x = 0; x < w; ++x) {
        const std::size_t i = static_cast<std::size_t>(y * w + x);
        if (m[i] || !undecided[i]) continue;
        bool hit = false;
        for (Index dy = -1; dy <= 1 && !hit; ++dy) {
          for (Index dx = -1; dx <= 1 && !hit; ++dx) {
            const Index yy = y + dy, xx = x + dx;
            if (yy < 0 || yy >= h || xx < 0 || xx >= w) continue;
            hit = m[static_cast<std::size_t>(yy * w + xx)] != 0;
          }
        }
        if (hit) {
          next[i] = 1;
          changed = true;
        }
      }
    }
    m.swap(next);
    return changed;
  };
  for (int step = 0; step < p.grow_px; ++step) {
    if (!grow_once(obj)) break;
  }

  // 8. objects: the object pixels, connected through one more absorption step (pieces of
  // one object that an edge band of up to two pixels still parts are one object), of at
  // least min_area_px object pixels, numbered in the raster order of their first pixel
  std::vector<std::uint8_t> conn = obj;
  grow_once(conn);
  std::vector<int> comp;
  std::vector<Index> csize;
  const int nc = components8(conn, h, w, comp, csize);
  std::vector<Index> osize(static_cast<std::size_t>(nc + 1), 0);
  for (std::size_t i = 0; i < N; ++i) {
    if (obj[i]) ++osize[static_cast<std::size_t>(comp[i])];
  }
  std::vector<int> renum(static_cast<std::size_t>(nc + 1), -1);
  int n = 0;
  for (std::size_t i = 0; i < N; ++i) {
    if (!obj[i]) continue;
    const std::size_t c = static_cast<std::size_t>(comp[i]);
    if (renum[c] < 0) renum[c] = osize[c] >= p.min_area_px ? ++n : 0;
  }
  std::vector<int> work(N, 0);
  for (std::size_t i = 0; i < N; ++i) {
    if (obj[i]) work[i] = renum[static_cast<std::size_t>(comp[i])];
  }
  for (Index y = 0; y < H; ++y) {
    const Index yy = std::min<Index>(y / p.zoom, h - 1);
    for (Index x = 0; x < W; ++x) {
      const Index xx = std::min<Index>(x / p.zoom, w - 1);
      labels(y, x) = work[static_cast<std::size_t>(yy * w + xx)];
    }
  }
  label_edges(ConstI32Map(labels.data(), H, W), edges);
  return n;
}

void label_edges(const ConstI32Map& labels, U8Map edges) {
  const Index H = labels.rows(), W = labels.cols();
  if (edges.rows() != H || edges.cols() != W) fail("edges: must have the labels' shape");
  for (Index y = 0; y < H; ++y) {
    for (Index x = 0; x < W; ++x) {
      const std::int32_t l = labels(y, x);
      const bool e = (x + 1 < W && labels(y, x + 1) != l) || (x > 0 && labels(y, x - 1) != l) ||
                     (y + 1 < H && labels(y + 1, x) != l) || (y > 0 && labels(y - 1, x) != l);
      edges(y, x) = e ? 1 : 0;
    }
  }
}

namespace {

/// Square dilation of a 0/1 image by radius r (separable max), borders outside = 0.
std::vector<std::uint8_t> dilate(const ConstU8Map& a, int r) {
  const Index H = a.rows(), W = a.cols();
  std::vector<std::uint8_t> row(static_cast<std::size_t>(H * W), 0), out(row.size(), 0);
  for (Index y = 0; y < H; ++y) {
    // running count of non-zero pixels over the window [x - r, x + r]
    Index cnt = 0;
    for (Index x = 0; x < std::min<Index>(r, W); ++x) cnt += a(y, x) != 0;
    for (Index x = 0; x < W; ++x) {
      if (x + r < W) cnt += a(y, x + r) != 0;
      if (x - r - 1 >= 0) cnt -= a(y, x - r - 1) != 0;
      row[static_cast<std::size_t>(y * W + x)] = cnt > 0;
    }
  }
  for (Index x = 0; x < W; ++x) {
    Index cnt = 0;
    for (Index y = 0; y < std::min<Index>(r, H); ++y)
      cnt += row[static_cast<std::size_t>(y * W + x)];
    for (Index y = 0; y < H; ++y) {
      if (y + r < H) cnt += row[static_cast<std::size_t>((y + r) * W + x)];
      if (y - r - 1 >= 0) cnt -= row[static_cast<std::size_t>((y - r - 1) * W + x)];
      out[static_cast<std::size_t>(y * W + x)] = cnt > 0;
    }
  }
  return out;
}

}  // namespace

long long edge_mismatch(const ConstU8Map& edges, const ConstU8Map& truth, int tol_px) {
  if (edges.rows() != truth.rows() || edges.cols() != truth.cols()) {
    fail("edges/truth: shapes differ");
  }
  if (tol_px < 0) fail("tol_px: must be >= 0, got " + std::to_string(tol_px));
  const Index H = edges.rows(), W = edges.cols();
  long long err = 0;
  if (tol_px == 0) {
    for (Index y = 0; y < H; ++y) {
      for (Index x = 0; x < W; ++x) err += (edges(y, x) != 0) != (truth(y, x) != 0);
    }
    return err;
  }
  const std::vector<std::uint8_t> dt = dilate(truth, tol_px), dp = dilate(edges, tol_px);
  for (Index y = 0; y < H; ++y) {
    for (Index x = 0; x < W; ++x) {
      const std::size_t i = static_cast<std::size_t>(y * W + x);
      err += (edges(y, x) != 0 && !dt[i]) + (truth(y, x) != 0 && !dp[i]);
    }
  }
  return err;
}

void region_moments(const ConstI32Map& labels, int n, const ConstU8Map& rgb, DMap out) {
  const Index H = labels.rows(), W = labels.cols();
  if (n < 0 || n > H * W) {
    fail("n: must be in [0, H * W] = [0, " + std::to_string(H * W) + "], got " + std::to_string(n));
  }
  if (rgb.rows() != H || rgb.cols() != 3 * W) fail("rgb: must be H x W x 3 like labels");
  if (out.rows() != n || out.cols() != kMomentColumns) fail("out: must be n x 17");
  const std::size_t nn = static_cast<std::size_t>(n) + 1;
  std::vector<double> m00(nn, 0), m10(nn, 0), m01(nn, 0), per(nn, 0), sr(nn, 0), sg(nn, 0),
      sb(nn, 0);
  for (Index y = 0; y < H; ++y) {
    for (Index x = 0; x < W; ++x) {
      const std::int32_t l = labels(y, x);
      if (l < 0 || l > n) fail("labels: a label outside [0, n]");
      if (l == 0) continue;
      const std::size_t s = static_cast<std::size_t>(l);
      m00[s] += 1.0;
      m10[s] += static_cast<double>(x);
      m01[s] += static_cast<double>(y);
      sr[s] += rgb(y, 3 * x);
      sg[s] += rgb(y, 3 * x + 1);
      sb[s] += rgb(y, 3 * x + 2);
      per[s] += (x + 1 >= W || labels(y, x + 1) != l) + (x == 0 || labels(y, x - 1) != l) +
                (y + 1 >= H || labels(y + 1, x) != l) + (y == 0 || labels(y - 1, x) != l);
    }
  }
  std::vector<double> xb(nn, 0), yb(nn, 0), mu20(nn, 0), mu11(nn, 0), mu02(nn, 0);
  for (std::size_t s = 1; s < nn; ++s) {
    if (m00[s] > 0) {
      xb[s] = m10[s] / m00[s];
      yb[s] = m01[s] / m00[s];
    }
  }
  for (Index y = 0; y < H; ++y) {
    for (Index x = 0; x < W; ++x) {
      const std::int32_t l = labels(y, x);
      if (l == 0) continue;
      const std::size_t s = static_cast<std::size_t>(l);
      const double dx = static_cast<double>(x) - xb[s], dy = static_cast<double>(y) - yb[s];
      mu20[s] += dx * dx;
      mu11[s] += dx * dy;
      mu02[s] += dy * dy;
    }
  }
  out.setZero();
  for (std::size_t s = 1; s < nn; ++s) {
    if (m00[s] <= 0) continue;
    const Index r = static_cast<Index>(s) - 1;
    const double a2 = m00[s] * m00[s];  // m00^((p + q + 2) / 2) with p + q = 2
    const double nu20 = mu20[s] / a2, nu11 = mu11[s] / a2, nu02 = mu02[s] / a2;
    const double vals[kMomentColumns] = {m00[s],
                                         m10[s],
                                         m01[s],
                                         mu20[s],
                                         mu11[s],
                                         mu02[s],
                                         nu20,
                                         nu11,
                                         nu02,
                                         nu20 + nu02,
                                         (nu20 - nu02) * (nu20 - nu02) + 4.0 * nu11 * nu11,
                                         0.5 * std::atan2(2.0 * mu11[s], mu20[s] - mu02[s]),
                                         per[s],
                                         m00[s],
                                         sr[s] / m00[s],
                                         sg[s] / m00[s],
                                         sb[s] / m00[s]};
    for (int c = 0; c < kMomentColumns; ++c) out(r, c) = vals[c];
  }
}

}  // namespace camproj::coersu
