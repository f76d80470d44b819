// Hole filling of recorded depth (camproj/holes.hpp).
//
// Where the time goes, and why it is laid out so: the holes are labelled in one raster
// pass that keeps only two rows of provisional labels (the hole pixels go to a list in
// raster order, which is all the later steps read); the two 5x5 dilations of the numpy
// twin become a 5x5 "paint" around each candidate hole pixel (a few percent of the frame)
// into one interleaved image of the two labels, zero between calls (the rim scan clears
// what it read); the rim scan reads only the 8-pixel blocks painted; the fits read the
// rim list. Pure C++ (Eigen maps), no Python.
#include "camproj/holes.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "simd.hpp"

namespace camproj::holes {

namespace {

/// The normal-equation sums of one hole's rim (u, v pixel coordinates, z metres).
struct Sums {
  double uu = 0, uv = 0, u = 0, vv = 0, v = 0, one = 0, uz = 0, vz = 0, z = 0;
};

/// A least-squares plane from its sums: good with >= 6 readings and a non-singular system.
struct Plane {
  bool good = false;
  double a = 0, b = 0, c = 0;
};

struct HoleWork {
  std::vector<std::int32_t> prev, cur;       // provisional labels of two rows, padded by one
  std::vector<std::int32_t> parent;          // union-find over provisional labels (0: none)
  std::vector<std::int32_t> hole_x, hole_y;  // hole pixels, raster order
  std::vector<std::int32_t> hole_lab;        // their provisional, then final labels
  std::vector<std::int32_t> final_of;        // provisional label -> hole number
  std::vector<std::int32_t> area, u0, u1, v0, v1;
  std::vector<std::uint8_t> ok, rows, blocks;  // blocks: painted 8-pixel blocks
  std::vector<std::int32_t>
      bs;  // 2 H W: per pixel the largest L, n - smallest L; zero between calls
  std::vector<std::int32_t> rim_u, rim_v, rim_lab, ext_u, ext_v, ext_lab;
  std::vector<float> rim_z, ext_z;
  std::vector<std::uint8_t> keep;
  std::vector<Sums> s1, s2;
  std::vector<Plane> p1, p2;
  std::vector<double> sq;
};

std::int32_t find(std::vector<std::int32_t>& parent, std::int32_t x) {
  while (parent[static_cast<std::size_t>(x)] != x) {
    const std::int32_t up = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(x)])];
    parent[static_cast<std::size_t>(x)] = up;  // path halving: roots do not change
    x = up;
  }
  return x;
}

/// Joins the sets of a and b under the smaller root: a set's root is its smallest label,
/// the label of its first pixel in raster order.
std::int32_t unite(std::vector<std::int32_t>& parent, std::int32_t a, std::int32_t b) {
  a = find(parent, a);
  b = find(parent, b);
  if (a < b) {
    parent[static_cast<std::size_t>(b)] = a;
    return a;
  }
  parent[static_cast<std::size_t>(a)] = b;
  return b;
}

void add(Sums& s, double u, double v, double z) {
  s.uu += u * u;
  s.uv += u * v;
  s.u += u;
  s.vv += v * v;
  s.v += v;
  s.one += 1.0;
  s.uz += u * z;
  s.vz += v * z;
  s.z += z;
}

Plane solve(const Sums& s) {
  // Gaussian elimination with partial pivoting (the LU of LAPACK's dgetf2: the first
  // largest pivot, multipliers by the pivot's reciprocal); |det| from its diagonal, as
  // numpy.linalg.det takes it. A hand-written 3x3: Eigen's PartialPivLU costs ~1500
  // instructions per solve here, this ~80.
  Plane p;
  if (!(s.one >= 6.0)) return p;
  double A[3][3] = {{s.uu, s.uv, s.u}, {s.uv, s.vv, s.v}, {s.u, s.v, s.one}};
  double b[3] = {s.uz, s.vz, s.z};
  for (int c = 0; c < 2; ++c) {
    int piv = c;
    for (int r = c + 1; r < 3; ++r) {
      if (std::fabs(A[r][c]) > std::fabs(A[piv][c])) piv = r;
    }
    if (A[piv][c] == 0.0) return p;  // singular: det 0
    if (piv != c) {
      for (int j = 0; j < 3; ++j) std::swap(A[c][j], A[piv][j]);
      std::swap(b[c], b[piv]);
    }
    const double inv = 1.0 / A[c][c];
    for (int r = c + 1; r < 3; ++r) {
      const double l = A[r][c] * inv;
      for (int j = c + 1; j < 3; ++j) A[r][j] -= l * A[c][j];
      b[r] -= l * b[c];
    }
  }
  if (!(std::fabs(A[0][0] * A[1][1] * A[2][2]) > 1e-9)) return p;
  p.c = b[2] / A[2][2];
  p.b = (b[1] - A[1][2] * p.c) / A[1][1];
  p.a = (b[0] - A[0][1] * p.b - A[0][2] * p.c) / A[0][0];
  p.good = true;
  return p;
}

double residual(const Plane& p, double u, double v, double z) {
  return p.a * u + p.b * v + p.c - z;  // the twin's order: ((a u + b v) + c) - z
}

/// out = in, n floats; whether one of them is `inf` (one vectorised pass).
CAMPROJ_CLONES bool copy_find_inf(const float* in, float* out, std::int32_t n, float inf) {
  std::int32_t bad = 0;
  for (std::int32_t i = 0; i < n; ++i) {
    out[i] = in[i];
    bad |= in[i] == inf;
  }
  return bad != 0;
}

/// The lowest set bit of a 4-bit mask.
constexpr std::int32_t kLowBit[16] = {0, 0, 1, 0, 2, 0, 1, 0, 3, 0, 1, 0, 2, 0, 1, 0};

/// Bit i set where p[i] <= 0 (i < 4; NaN: clear).
inline unsigned hole_bits(const float* p) {
#if CAMPROJ_SSE2
  return static_cast<unsigned>(_mm_movemask_ps(_mm_cmple_ps(_mm_loadu_ps(p), _mm_setzero_ps())));
#else
  return (p[0] <= 0.0f) | (p[1] <= 0.0f) << 1 | (p[2] <= 0.0f) << 2 | (p[3] <= 0.0f) << 3;
#endif
}

}  // namespace

HoleFillStats fill_surface_holes(const ConstFMap& depth_m, int max_hole_px, double hole_fit_rms_m,
                                 FMap out) {
  const Eigen::Index H = depth_m.rows(), W = depth_m.cols();
  if (out.rows() != H || out.cols() != W) {
    throw std::invalid_argument("out: must have depth_m's shape");
  }
  if (max_hole_px < 0) throw std::invalid_argument("max_hole_px: must be >= 0");
  if (!(std::isfinite(hole_fit_rms_m) && hole_fit_rms_m >= 0.0)) {
    throw std::invalid_argument("hole_fit_rms_m: must be finite and >= 0");
  }
  if (H > 0 && W > std::numeric_limits<std::int32_t>::max() / H) {
    throw std::invalid_argument("depth_m: more than 2^31 - 1 pixels");
  }
  HoleFillStats st;
  if (H == 0 || W == 0) return st;
  const std::int32_t h = static_cast<std::int32_t>(H), w = static_cast<std::int32_t>(W);
  const float* z = depth_m.data();
  float* o = out.data();
  const float inf = std::numeric_limits<float>::infinity();
  if (copy_find_inf(z, o, h * w, inf)) {
    throw std::invalid_argument("depth_m: +inf is not a reading (0: none)");
  }

  thread_local HoleWork k;
  // 1. Holes, 8-connected, numbered in raster order of their first pixel.
  k.prev.assign(static_cast<std::size_t>(w) + 2, 0);
  k.cur.assign(static_cast<std::size_t>(w) + 2, 0);
  k.parent.assign(1, 0);
  k.hole_x.clear();
  k.hole_y.clear();
  std::size_t clear_from = 0, clear_to = 0;  // the hole pixels of row y - 2 in the list
  k.hole_lab.clear();
  for (std::int32_t y = 0; y < h; ++y) {
    const float* row = z + static_cast<std::size_t>(y) * static_cast<std::size_t>(w);
    const std::int32_t* up = k.prev.data() + 1;
    std::int32_t* me = k.cur.data() + 1;
    // me still holds row y - 2's labels: clear just those (its hole pixels in the list)
    for (std::size_t i = clear_from; i < clear_to; ++i) me[k.hole_x[i]] = 0;
    clear_from = clear_to;
    clear_to = k.hole_x.size();
    auto label = [&](std::int32_t x) {
      std::int32_t l;
      if (up[x]) {
        l = up[x];  // N: its row neighbours and W are already joined to it
      } else if (up[x + 1]) {
        l = up[x + 1];
        if (up[x - 1]) {
          l = unite(k.parent, l, up[x - 1]);
        } else if (me[x - 1]) {
          l = unite(k.parent, l, me[x - 1]);
        }
      } else if (up[x - 1]) {
        l = up[x - 1];
      } else if (me[x - 1]) {
        l = me[x - 1];
      } else {
        l = static_cast<std::int32_t>(k.parent.size());
        k.parent.push_back(l);
      }
      me[x] = l;
      k.hole_x.push_back(x);
      k.hole_y.push_back(y);
      k.hole_lab.push_back(l);
    };
    std::int32_t x = 0;
    for (; x + 4 <= w; x += 4) {
      for (unsigned m = hole_bits(row + x); m; m &= m - 1) label(x + kLowBit[m]);
    }
    for (; x < w; ++x) {
      if (row[x] <= 0.0f) label(x);
    }
    std::swap(k.prev, k.cur);
  }
  const std::int32_t nprov = static_cast<std::int32_t>(k.parent.size()) - 1;
  if (nprov == 0) return st;
  k.final_of.assign(static_cast<std::size_t>(nprov) + 1, 0);
  std::int32_t nh = 0;
  for (std::int32_t l = 1; l <= nprov; ++l) {
    const std::int32_t r = find(k.parent, l);
    k.final_of[static_cast<std::size_t>(l)] =
        r == l ? ++nh : k.final_of[static_cast<std::size_t>(r)];
  }
  const std::int32_t n = nh + 1;  // hole numbers 1..nh; 0: none
  const auto N = static_cast<std::size_t>(n);
  st.holes = nh;
  k.area.assign(N, 0);
  k.u0.assign(N, w);
  k.v0.assign(N, h);
  k.u1.assign(N, -1);
  k.v1.assign(N, -1);
  for (std::size_t i = 0; i < k.hole_x.size(); ++i) {
    const std::int32_t L = k.final_of[static_cast<std::size_t>(k.hole_lab[i])];
    k.hole_lab[i] = L;
    const std::int32_t y = k.hole_y[i], x = k.hole_x[i];
    const auto j = static_cast<std::size_t>(L);
    ++k.area[j];
    k.u0[j] = std::min(k.u0[j], x);
    k.u1[j] = std::max(k.u1[j], x);
    k.v0[j] = std::min(k.v0[j], y);
    k.v1[j] = std::max(k.v1[j], y);
  }
  // 2. Candidates and their rims: the largest and smallest candidate within 2 px.
  k.ok.assign(N, 0);
  for (std::int32_t L = 1; L < n; ++L) {
    const auto j = static_cast<std::size_t>(L);
    k.ok[j] = k.area[j] <= max_hole_px && k.u0[j] > 0 && k.v0[j] > 0 && k.u1[j] < w - 1 &&
              k.v1[j] < h - 1;
    st.candidates += k.ok[j];
  }
  const std::size_t HW = static_cast<std::size_t>(h) * static_cast<std::size_t>(w);
  if (k.bs.size() != 2 * HW) k.bs.assign(2 * HW, 0);
  k.rows.assign(static_cast<std::size_t>(h), 0);
  const std::size_t nb = (static_cast<std::size_t>(w) + 7) / 8;  // 8-pixel blocks per row
  if (k.blocks.size() != static_cast<std::size_t>(h) * nb) {
    k.blocks.assign(static_cast<std::size_t>(h) * nb, 0);  // zero between calls, as big
  }
  for (std::size_t i = 0; i < k.hole_x.size(); ++i) {
    const std::int32_t L = k.hole_lab[i];
    if (!k.ok[static_cast<std::size_t>(L)]) continue;
    const std::int32_t y = k.hole_y[i], x = k.hole_x[i];
    const std::int32_t ya = std::max(y - 2, 0), yb = std::min(y + 2, h - 1);
    const std::int32_t xa = std::max(x - 2, 0), xb = std::min(x + 2, w - 1);
    const std::int32_t inv = n - L;  // the smallest number is the largest n - L
    for (std::int32_t yy = ya; yy <= yb; ++yy) {
      k.rows[static_cast<std::size_t>(yy)] = 1;
      std::uint8_t* blk = k.blocks.data() + static_cast<std::size_t>(yy) * nb;
      for (std::int32_t bx = xa >> 3; bx <= xb >> 3; ++bx) blk[bx] = 1;
      std::int32_t* q =
          k.bs.data() + 2 * static_cast<std::size_t>(yy) * static_cast<std::size_t>(w);
      for (std::int32_t xx = xa; xx <= xb; ++xx) {
        q[2 * xx] = std::max(q[2 * xx], L);
        q[2 * xx + 1] = std::max(q[2 * xx + 1], inv);
      }
    }
  }
  k.rim_u.clear();
  k.rim_v.clear();
  k.rim_lab.clear();
  k.rim_z.clear();
  k.ext_u.clear();
  k.ext_v.clear();
  k.ext_lab.clear();
  k.ext_z.clear();
  for (std::int32_t y = 0; y < h; ++y) {
    if (!k.rows[static_cast<std::size_t>(y)]) continue;
    const std::size_t r0 = static_cast<std::size_t>(y) * static_cast<std::size_t>(w);
    std::int32_t* q = k.bs.data() + 2 * r0;
    const float* row = z + r0;
    auto take = [&](std::int32_t x) {
      const std::int32_t L = q[2 * x], S = n - q[2 * x + 1];
      q[2 * x] = 0;
      q[2 * x + 1] = 0;
      if (!(row[x] > 0.0f)) return;
      k.rim_u.push_back(x);
      k.rim_v.push_back(y);
      k.rim_lab.push_back(L);
      k.rim_z.push_back(row[x]);
      if (S != L) {
        k.ext_u.push_back(x);
        k.ext_v.push_back(y);
        k.ext_lab.push_back(S);
        k.ext_z.push_back(row[x]);
      }
    };
    std::uint8_t* blk = k.blocks.data() + static_cast<std::size_t>(y) * nb;
    for (std::size_t bx = 0; bx < nb; ++bx) {
      if (!blk[bx]) continue;
      blk[bx] = 0;
      const std::int32_t x0 = static_cast<std::int32_t>(bx) * 8;
      const std::int32_t x1 = std::min(x0 + 8, w);
      for (std::int32_t x = x0; x < x1; ++x) {
        if (q[2 * x]) take(x);
      }
    }
  }
  k.rim_u.insert(k.rim_u.end(), k.ext_u.begin(), k.ext_u.end());
  k.rim_v.insert(k.rim_v.end(), k.ext_v.begin(), k.ext_v.end());
  k.rim_lab.insert(k.rim_lab.end(), k.ext_lab.begin(), k.ext_lab.end());
  k.rim_z.insert(k.rim_z.end(), k.ext_z.begin(), k.ext_z.end());
  const std::size_t R = k.rim_lab.size();
  // 3. The rim planes: all readings, then those within 5 hole_fit_rms_m of the first plane.
  k.s1.assign(N, Sums{});
  for (std::size_t i = 0; i < R; ++i) {
    add(k.s1[static_cast<std::size_t>(k.rim_lab[i])], k.rim_u[i], k.rim_v[i], k.rim_z[i]);
  }
  k.p1.resize(N);
  for (std::size_t j = 1; j < N; ++j) k.p1[j] = k.ok[j] ? solve(k.s1[j]) : Plane{};
  const double keep_m = 5.0 * hole_fit_rms_m;
  k.keep.resize(R);
  k.s2.assign(N, Sums{});
  for (std::size_t i = 0; i < R; ++i) {
    const auto j = static_cast<std::size_t>(k.rim_lab[i]);
    const double zi = k.rim_z[i];
    k.keep[i] = k.p1[j].good && std::fabs(residual(k.p1[j], k.rim_u[i], k.rim_v[i], zi)) < keep_m;
    if (k.keep[i]) add(k.s2[j], k.rim_u[i], k.rim_v[i], zi);
  }
  k.p2.resize(N);
  for (std::size_t j = 1; j < N; ++j) k.p2[j] = k.ok[j] ? solve(k.s2[j]) : Plane{};
  k.sq.assign(N, 0.0);
  for (std::size_t i = 0; i < R; ++i) {
    if (!k.keep[i]) continue;
    const auto j = static_cast<std::size_t>(k.rim_lab[i]);
    const double r = residual(k.p2[j], k.rim_u[i], k.rim_v[i], k.rim_z[i]);
    k.sq[j] += r * r;
  }
  // 4. Fill: a good refit over >= 90 % of the rim, within hole_fit_rms_m RMS.
  for (std::size_t j = 1; j < N; ++j) {
    const double count = k.s1[j].one, kept = k.s2[j].one;
    const bool fill = k.ok[j] && count >= 6.0 && kept >= std::max(6.0, 0.9 * count) &&
                      k.p2[j].good && std::sqrt(k.sq[j] / kept) <= hole_fit_rms_m &&
                      std::isfinite(k.p2[j].a) && std::isfinite(k.p2[j].b) &&
                      std::isfinite(k.p2[j].c);
    k.ok[j] = fill;
    st.filled += fill;
  }
  for (std::size_t i = 0; i < k.hole_x.size(); ++i) {
    const auto j = static_cast<std::size_t>(k.hole_lab[i]);
    if (!k.ok[j]) continue;
    const std::int32_t y = k.hole_y[i], x = k.hole_x[i];
    const Plane& p = k.p2[j];
    o[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)] =
        static_cast<float>(p.a * x + p.b * y + p.c);
    ++st.filled_px;
  }
  return st;
}

}  // namespace camproj::holes
