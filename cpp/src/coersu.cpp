// COERSU's region-edge segmentation, edge-mismatch error and region moments; the method
// and its exact arithmetic are documented in camproj/coersu.hpp.
#include "camproj/coersu.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "simd.hpp"

namespace camproj::coersu {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

using Index = std::ptrdiff_t;

/// A float image of 3 channels, interleaved, h x w (a view of a workspace buffer).
struct Img {
  Index h = 0, w = 0, c = 3;
  float* v = nullptr;
};

/// Every buffer of segment(), kept per thread between calls: once they have grown to the
/// frame's size a call allocates nothing (vectors are resized and refilled, not rebuilt).
struct SegWork {
  std::vector<float> img, tmp, pad, acc, gx2, gy2, g2;
  std::vector<std::uint8_t> edge, obj, undecided, conn, next, hrow;
  std::vector<int> region, parent, comp, work;
  std::vector<Index> rsize, stack, osize;
  std::vector<double> rsum;
  std::vector<std::uint8_t> kind;
  std::vector<int> renum, root_label;
  std::vector<float> vals;
};

SegWork& seg_work() {
  thread_local SegWork w;
  return w;
}

template <class T>
T* sized(std::vector<T>& v, std::size_t n) {
  if (v.size() < n) v.resize(n);
  return v.data();
}

void zoom_out(const ConstU8Map& rgb, int zoom, SegWork& ws, Img& out) {
  out.h = rgb.rows() / zoom;
  out.w = rgb.cols() / 3 / zoom;
  const std::size_t n = static_cast<std::size_t>(out.h * out.w * 3);
  out.v = sized(ws.img, n);
  const std::uint8_t* src = rgb.data();
  const Index stride = rgb.cols();
  if (zoom == 1) {  // float(s) / 1.0f = float(s)
    for (Index y = 0; y < out.h; ++y) {
      const std::uint8_t* r = src + y * stride;
      float* o = out.v + y * out.w * 3;
      for (Index j = 0; j < out.w * 3; ++j) o[j] = static_cast<float>(r[j]);
    }
    return;
  }
  const float den = static_cast<float>(zoom * zoom);
  for (Index y = 0; y < out.h; ++y) {
    for (Index x = 0; x < out.w; ++x) {
      for (Index k = 0; k < 3; ++k) {
        int s = 0;
        for (int dy = 0; dy < zoom; ++dy) {
          const std::uint8_t* r = src + (y * zoom + dy) * stride;
          for (int dx = 0; dx < zoom; ++dx) s += r[(x * zoom + dx) * 3 + k];
        }
        out.v[(y * out.w + x) * 3 + k] = static_cast<float>(s) / den;
      }
    }
  }
}

/// acc[j] += k * s[j], j < n (one IEEE multiply and add each: the same bits on AVX2).
CAMPROJ_CLONES void axpy(float k, const float* s, float* acc, Index n) {
  for (Index j = 0; j < n; ++j) acc[j] += k * s[j];
}

/// acc[j] = k * s[j], j < n.
CAMPROJ_CLONES void scale(float k, const float* s, float* acc, Index n) {
  for (Index j = 0; j < n; ++j) acc[j] = k * s[j];
}

void gaussian(Img& img, double sigma, SegWork& ws) {
  if (sigma <= 0.0) return;
  const int r = static_cast<int>(std::ceil(3.0 * sigma));
  double kd[64];  // r <= 30 (sigma <= 10)
  double sum = 0.0;
  for (int i = -r; i <= r; ++i) {
    kd[i + r] = std::exp(-(i * i) / (2.0 * sigma * sigma));
    sum += kd[i + r];
  }
  float k[64];
  for (int i = 0; i <= 2 * r; ++i) k[i] = static_cast<float>(kd[i] / sum);
  const Index h = img.h, w = img.w, C = img.c, row = w * C;
  // Each output value is acc = 0; acc += k_i * v_i in tap order, as in the twin: the loops
  // run tap-outer, pixel-inner over padded rows so that the pixel loop vectorises.
  float* tmp = sized(ws.tmp, static_cast<std::size_t>(h * row));
  float* pad = sized(ws.pad, static_cast<std::size_t>((w + 2 * r) * C));
  float* acc = sized(ws.acc, static_cast<std::size_t>(row));
  for (Index y = 0; y < h; ++y) {
    const float* src = img.v + y * row;
    for (Index x = -r; x < 0; ++x) {
      for (Index c = 0; c < C; ++c) pad[(x + r) * C + c] = src[c];
    }
    std::copy(src, src + row, pad + r * C);
    for (Index x = w; x < w + r; ++x) {
      for (Index c = 0; c < C; ++c) pad[(x + r) * C + c] = src[(w - 1) * C + c];
    }
    // acc = 0 then acc += k_0 v_0 is k_0 v_0 itself (the values are >= 0): stored directly
    float* out = tmp + y * row;
    scale(k[0], pad, out, row);
    for (int i = 1; i <= 2 * r; ++i) axpy(k[i], pad + i * C, out, row);
  }
  for (Index y = 0; y < h; ++y) {
    scale(k[0], tmp + std::clamp<Index>(y - r, 0, h - 1) * row, acc, row);
    for (int i = -r + 1; i <= r; ++i) {
      axpy(k[i + r], tmp + std::clamp<Index>(y + i, 0, h - 1) * row, acc, row);
    }
    std::copy(acc, acc + row, img.v + y * row);
  }
}

/// One row of per-channel squared Sobel derivatives: gx2[j], gy2[j] for j < n = 3 w, from
/// the padded rows up, mid, dn (3 (w + 2) floats each, one replicated pixel either side).
CAMPROJ_CLONES void sobel_row(const float* up, const float* mid, const float* dn, Index n,
                              float* gx2, float* gy2) {
  for (Index j = 0; j < n; ++j) {
    const Index l = j, m = j + 3, rr = j + 6;
    const float gx = (up[rr] + 2.0f * mid[rr] + dn[rr]) - (up[l] + 2.0f * mid[l] + dn[l]);
    const float gy = (dn[l] + 2.0f * dn[m] + dn[rr]) - (up[l] + 2.0f * up[m] + up[rr]);
    gx2[j] = gx * gx;
    gy2[j] = gy * gy;
  }
}

/// g2 = sum over c of gx^2 then gy^2, in that order (acc = 0; acc += gx0^2; acc += gy0^2 ...).
void sobel_g2(const Img& I, SegWork& ws, float* g2) {
  const Index h = I.h, w = I.w, C = I.c, prow = (w + 2) * C;
  // the image padded by one replicated pixel on every side
  float* P = sized(ws.pad, static_cast<std::size_t>((h + 2) * prow));
  for (Index y = -1; y <= h; ++y) {
    const float* src = I.v + std::clamp<Index>(y, 0, h - 1) * w * C;
    float* dst = P + (y + 1) * prow;
    for (Index c = 0; c < C; ++c) {
      dst[c] = src[c];
      dst[(w + 1) * C + c] = src[(w - 1) * C + c];
    }
    std::copy(src, src + w * C, dst + C);
  }
  float* gx2 = sized(ws.gx2, static_cast<std::size_t>(w * C));
  float* gy2 = sized(ws.gy2, static_cast<std::size_t>(w * C));
  for (Index y = 0; y < h; ++y) {
    const float* up = P + y * prow;
    sobel_row(up, up + prow, up + 2 * prow, w * C, gx2, gy2);
    float* out = g2 + y * w;
    for (Index x = 0; x < w; ++x) {
      const float* a = gx2 + x * C;
      const float* b = gy2 + x * C;
      float acc = 0.0f;
      for (Index c = 0; c < C; ++c) {
        acc += a[c];
        acc += b[c];
      }
      out[x] = acc;
    }
  }
}

/// Hysteresis: weak pixels 8-connected through weak pixels to a strong one.
void hysteresis(const float* g2, Index h, Index w, float low2, float high2, SegWork& ws,
                std::uint8_t* edge) {
  const std::size_t N = static_cast<std::size_t>(h * w);
  std::fill(edge, edge + N, 0);
  std::vector<Index>& stack = ws.stack;
  stack.clear();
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
}

/// Union-find root with path halving. Every set's root is its smallest index, and every
/// parent pointer points to a smaller (or the same) index.
inline int find_root(int* parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

/// Pixel i joins the set of q (an earlier pixel); r: i's root so far (-1: none). Returns
/// the root of the union (the smaller of the two roots: the other is hung under it).
inline int join(int* parent, int r, int q) {
  const int rq = find_root(parent, q);
  if (r < 0 || r == rq) return rq;
  const int lo = std::min(r, rq), hi = std::max(r, rq);
  parent[hi] = lo;
  return lo;
}

/// Numbers the sets of parent (over the pixels with in[i]) 1.. in the raster order of
/// their first pixel, as a flood fill seeded in raster order numbers its components; lab
/// gets the numbers (0 off the mask), size[label] the counts. Returns the count. One pass:
/// a parent precedes its child, so its number is known (and is its root's: induction).
int number_sets(const int* parent, const std::uint8_t* in, std::size_t N, int* lab,
                std::vector<Index>& size) {
  size.assign(1, 0);
  int n = 0;
  for (std::size_t i = 0; i < N; ++i) {
    if (!in[i]) {
      lab[i] = 0;
      continue;
    }
    const int q = parent[i];
    if (q == static_cast<int>(i)) {  // the set's first pixel in raster order is its root
      lab[i] = ++n;
      size.push_back(0);
    } else {
      lab[i] = lab[q];
    }
    ++size[static_cast<std::size_t>(lab[i])];
  }
  return n;
}

/// 8-connected components of mask (non-zero), numbered 1.. in raster order of their first
/// pixel; returns the count, fills lab (0 off the mask) and the sizes (index = label).
int components8(const std::uint8_t* mask, Index h, Index w, SegWork& ws, int* lab,
                std::vector<Index>& size) {
  const std::size_t N = static_cast<std::size_t>(h * w);
  int* parent = sized(ws.parent, N);
  for (Index y = 0; y < h; ++y) {
    for (Index x = 0; x < w; ++x) {
      const Index i = y * w + x;
      if (!mask[i]) continue;
      int r = -1;
      if (x > 0 && mask[i - 1]) r = join(parent, r, static_cast<int>(i - 1));
      if (y > 0) {
        const Index u = i - w;
        if (x > 0 && mask[u - 1]) r = join(parent, r, static_cast<int>(u - 1));
        if (mask[u]) r = join(parent, r, static_cast<int>(u));
        if (x + 1 < w && mask[u + 1]) r = join(parent, r, static_cast<int>(u + 1));
      }
      parent[i] = r < 0 ? static_cast<int>(i) : r;
    }
  }
  return number_sets(parent, mask, N, lab, size);
}

/// 3 x 3 dilation of a 0/1 image (outside = 0) into out.
void dilate3(const std::uint8_t* m, Index h, Index w, std::uint8_t* hrow, std::uint8_t* out) {
  for (Index y = 0; y < h; ++y) {
    const std::uint8_t* a = m + y * w;
    std::uint8_t* o = hrow + y * w;
    o[0] = a[0] | (w > 1 ? a[1] : 0);
    for (Index x = 1; x + 1 < w; ++x) o[x] = a[x - 1] | a[x] | a[x + 1];
    if (w > 1) o[w - 1] = a[w - 2] | a[w - 1];
  }
  for (Index y = 0; y < h; ++y) {
    const std::uint8_t* c = hrow + y * w;
    const std::uint8_t* u = y > 0 ? c - w : c;
    const std::uint8_t* d = y + 1 < h ? c + w : c;
    std::uint8_t* o = out + y * w;
    for (Index x = 0; x < w; ++x) o[x] = u[x] | c[x] | d[x];
  }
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
  SegWork& ws = seg_work();
  Img I;
  zoom_out(rgb, p.zoom, ws, I);
  gaussian(I, p.sigma_px, ws);
  const Index h = I.h, w = I.w;
  const std::size_t N = static_cast<std::size_t>(h * w);
  const double lo = std::min(p.edge_low, p.edge_high);
  float* g2 = sized(ws.g2, N);
  sobel_g2(I, ws, g2);
  std::uint8_t* E = sized(ws.edge, N);
  hysteresis(g2, h, w, static_cast<float>(lo * lo), static_cast<float>(p.edge_high * p.edge_high),
             ws, E);

  // 5. region growing over the non-edge pixels (4-neighbours, colour step <= color_tol):
  // the components of the join relation, by union-find over the left and upper
  // neighbours (the same components as a flood fill), numbered in the raster order of
  // their first pixel as the flood fill seeded in raster order numbers them
  const float tol = static_cast<float>(p.color_tol);
  const float* V = I.v;
  auto joins = [&](Index a, Index b) {
    return std::fabs(V[a * 3] - V[b * 3]) <= tol && std::fabs(V[a * 3 + 1] - V[b * 3 + 1]) <= tol &&
           std::fabs(V[a * 3 + 2] - V[b * 3 + 2]) <= tol;
  };
  int* parent = sized(ws.parent, N);
  std::uint8_t* inside = sized(ws.undecided, N);  // not an edge (reused below)
  for (std::size_t i = 0; i < N; ++i) inside[i] = !E[i];
  for (Index y = 0; y < h; ++y) {
    for (Index x = 0; x < w; ++x) {
      const Index i = y * w + x;
      if (!inside[i]) continue;
      int r = -1;
      if (x > 0 && inside[i - 1] && joins(i, i - 1)) r = join(parent, r, static_cast<int>(i - 1));
      if (y > 0 && inside[i - w] && joins(i, i - w)) r = join(parent, r, static_cast<int>(i - w));
      parent[i] = r < 0 ? static_cast<int>(i) : r;
    }
  }
  int* region = sized(ws.region, N);
  std::vector<Index>& rsize = ws.rsize;
  const int nr = number_sets(parent, inside, N, region, rsize);
  std::vector<double>& rsum = ws.rsum;  // per region (index = label) R, G, B sums
  rsum.assign(static_cast<std::size_t>(3 * (nr + 1)), 0.0);
  for (std::size_t i = 0; i < N; ++i) {  // raster-order sums, as the twin's bincount
    if (!region[i]) continue;
    double* rs = rsum.data() + static_cast<std::size_t>(region[i]) * 3;
    for (std::size_t c = 0; c < 3; ++c) rs[c] += static_cast<double>(V[i * 3 + c]);
  }

  // 6. the background colour: lower median of the outermost ring, per channel
  double bref[3];
  std::vector<float>& vals = ws.vals;
  for (Index c = 0; c < 3; ++c) {
    vals.clear();
    for (Index y = 0; y < h; ++y) {
      for (Index x = 0; x < w; ++x) {
        if (y == 0 || y == h - 1 || x == 0 || x == w - 1) vals.push_back(V[(y * w + x) * 3 + c]);
        if (y > 0 && y < h - 1 && x == 0 && w > 2) x = w - 2;  // skip the inner pixels
      }
    }
    const std::size_t mid = (vals.size() - 1) / 2;
    std::nth_element(vals.begin(), vals.begin() + static_cast<Index>(mid), vals.end());
    bref[c] = static_cast<double>(vals[mid]);
  }
  // per region: 0 undecided (small), 1 background, 2 object seed
  std::vector<std::uint8_t>& kind = ws.kind;
  kind.assign(static_cast<std::size_t>(nr + 1), 0);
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
  std::uint8_t* obj = sized(ws.obj, N);
  std::uint8_t* undecided = inside;
  for (std::size_t i = 0; i < N; ++i) {
    const std::uint8_t k = E[i] ? 0 : kind[static_cast<std::size_t>(region[i])];
    obj[i] = k == 2;
    undecided[i] = k == 0;
  }
  // one step: every undecided pixel with an 8-neighbour in m joins m, i.e.
  // m | (undecided & dilate3x3(m)); false if none did
  std::uint8_t* hrow = sized(ws.hrow, N);
  std::uint8_t* dil = sized(ws.next, N);
  auto grow_once = [&](std::uint8_t* m) {
    dilate3(m, h, w, hrow, dil);
    std::uint8_t changed = 0;
    for (std::size_t i = 0; i < N; ++i) {
      const std::uint8_t add = static_cast<std::uint8_t>(undecided[i] & dil[i] & (m[i] ^ 1));
      changed |= add;
      m[i] |= add;
    }
    return changed != 0;
  };
  for (int step = 0; step < p.grow_px; ++step) {
    if (!grow_once(obj)) break;
  }

  // 8. objects: the object pixels, connected through one more absorption step (pieces of
  // one object that an edge band of up to two pixels still parts are one object), of at
  // least min_area_px object pixels, numbered in the raster order of their first pixel
  std::uint8_t* conn = sized(ws.conn, N);
  std::copy(obj, obj + N, conn);
  grow_once(conn);
  int* comp = sized(ws.comp, N);
  std::vector<Index> csize;
  csize.swap(ws.osize);
  const int nc = components8(conn, h, w, ws, comp, csize);
  std::vector<Index>& osize = csize;
  osize.assign(static_cast<std::size_t>(nc + 1), 0);
  for (std::size_t i = 0; i < N; ++i) {
    if (obj[i]) ++osize[static_cast<std::size_t>(comp[i])];
  }
  std::vector<int>& renum = ws.renum;
  renum.assign(static_cast<std::size_t>(nc + 1), -1);
  int n = 0;
  for (std::size_t i = 0; i < N; ++i) {
    if (!obj[i]) continue;
    const std::size_t c = static_cast<std::size_t>(comp[i]);
    if (renum[c] < 0) renum[c] = osize[c] >= p.min_area_px ? ++n : 0;
  }
  int* work = sized(ws.work, N);
  for (std::size_t i = 0; i < N; ++i) {
    work[i] = obj[i] ? renum[static_cast<std::size_t>(comp[i])] : 0;
  }
  csize.swap(ws.osize);
  std::int32_t* L = labels.data();
  for (Index y = 0; y < H; ++y) {
    const Index yy = std::min<Index>(y / p.zoom, h - 1);
    const int* src = work + yy * w;
    std::int32_t* dst = L + y * W;
    if (p.zoom == 1 && W == w) {
      std::copy(src, src + W, dst);
      continue;
    }
    for (Index x = 0; x < W; ++x) dst[x] = src[std::min<Index>(x / p.zoom, w - 1)];
  }
  label_edges(ConstI32Map(labels.data(), H, W), edges);
  return n;
}

void label_edges(const ConstI32Map& labels, U8Map edges) {
  const Index H = labels.rows(), W = labels.cols();
  if (edges.rows() != H || edges.cols() != W) fail("edges: must have the labels' shape");
  const std::int32_t* L = labels.data();
  std::uint8_t* out = edges.data();
  for (Index y = 0; y < H; ++y) {
    const std::int32_t* c = L + y * W;
    const std::int32_t* u = y > 0 ? c - W : c;      // a missing neighbour reads the pixel
    const std::int32_t* d = y + 1 < H ? c + W : c;  // itself: no label change
    std::uint8_t* o = out + y * W;
    o[0] = (W > 1 && c[1] != c[0]) || u[0] != c[0] || d[0] != c[0];
    for (Index x = 1; x + 1 < W; ++x) {
      const std::int32_t l = c[x];
      o[x] = (c[x + 1] != l) | (c[x - 1] != l) | (d[x] != l) | (u[x] != l);
    }
    if (W > 1) o[W - 1] = c[W - 2] != c[W - 1] || u[W - 1] != c[W - 1] || d[W - 1] != c[W - 1];
  }
}

namespace {

/// Square dilation of a 0/1 image by radius r (separable max), borders outside = 0, into a
/// per-thread buffer (slot 0 or 1), returned.
const std::uint8_t* dilate(const ConstU8Map& a, int r, int slot) {
  thread_local std::vector<std::uint8_t> bufs[3];
  const Index H = a.rows(), W = a.cols();
  const std::size_t N = static_cast<std::size_t>(H * W);
  std::uint8_t* row = sized(bufs[2], N);
  std::uint8_t* out = sized(bufs[slot], N);
  const std::uint8_t* src = a.data();
  for (Index y = 0; y < H; ++y) {
    const std::uint8_t* s = src + y * W;
    std::uint8_t* o = row + y * W;
    for (Index x = 0; x < W; ++x) o[x] = s[x] != 0;
    // o[x] = any of s[x - r .. x + r] (inside the row)
    for (int d = 1; d <= r && d < W; ++d) {
      for (Index x = 0; x + d < W; ++x) o[x] |= s[x + d] != 0;
      for (Index x = d; x < W; ++x) o[x] |= s[x - d] != 0;
    }
  }
  for (Index y = 0; y < H; ++y) {
    std::uint8_t* o = out + y * W;
    const Index y0 = std::max<Index>(0, y - r), y1 = std::min<Index>(H - 1, y + r);
    std::copy(row + y0 * W, row + y0 * W + W, o);
    for (Index yy = y0 + 1; yy <= y1; ++yy) {
      const std::uint8_t* q = row + yy * W;
      for (Index x = 0; x < W; ++x) o[x] |= q[x];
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
  const std::uint8_t* dt = dilate(truth, tol_px, 0);
  const std::uint8_t* dp = dilate(edges, tol_px, 1);
  const std::uint8_t* e = edges.data();
  const std::uint8_t* t = truth.data();
  for (Index y = 0; y < H; ++y) {
    int row = 0;  // per row: a sum the compiler vectorises
    for (Index x = y * W; x < (y + 1) * W; ++x) {
      row += ((e[x] != 0) & (dt[x] == 0)) + ((t[x] != 0) & (dp[x] == 0));
    }
    err += row;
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
