// Pattern kernels of the feedback projection; the math is documented in camproj/raster.hpp.
// Seed §3.4: M_pi = [R_p T_p; 0 1] M_ci, m_pi = M_pi / Z_pi, then the projector's
// intrinsics; "a bitmap is generated with a black background and white line segments".
#include "camproj/raster.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

namespace camproj::raster {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Intrinsics {
  double fx, s, cx, fy, cy;
};

Intrinsics check_intrinsics(const Eigen::Matrix3d& K) {
  if (!K.allFinite()) fail("K_p: must be finite");
  if (K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    fail("K_p: must be a pinhole matrix [[fx,s,cx],[0,fy,cy],[0,0,1]]");
  }
  if (!(K(0, 0) > 0.0 && K(1, 1) > 0.0)) fail("K_p: fx and fy must be > 0");
  return {K(0, 0), K(0, 1), K(0, 2), K(1, 1), K(1, 2)};
}

void check_pose(const Eigen::Matrix4d& T) {
  if (!T.allFinite()) fail("T_p_w: must be finite");
  const Eigen::RowVector4d last(0.0, 0.0, 0.0, 1.0);
  if (!((T.row(3) - last).cwiseAbs().maxCoeff() <= kLastRowTolerance)) {
    fail("T_p_w: last row must be [0, 0, 0, 1]");
  }
}

inline double clip01(double x) { return std::min(std::max(x, 0.0), 1.0); }  // NaN stays NaN

/// One segment, in the twin's terms.
struct Segment {
  double x0, y0, x1, y1;  // p0, p1
  double dx, dy, L2;      // d = p1 - p0, L2 = d·d
  double r;               // w / 2 + 0.5
};

/// The twin's value of pixel (uf, vf); cy = (vf - y0) * dy (the same for a whole row).
inline std::uint8_t level(const Segment& s, double uf, double vf, double cy) {
  double t = 0.0;
  if (s.L2 > 0.0) t = clip01(((uf - s.x0) * s.dx + cy) / s.L2);
  const double du = uf - (s.x0 + t * s.dx);
  const double dv = vf - (s.y0 + t * s.dy);
  const double dist = std::sqrt(du * du + dv * dv);
  const double value = std::floor(255.0 * clip01(s.r - dist) + 0.5);
  return value >= 1.0 ? static_cast<std::uint8_t>(value) : std::uint8_t{0};  // NaN -> 0
}

/// The twin's formula over pixels [ua, ub] of one row.
inline void exact_run(const Segment& s, std::uint8_t* row, Eigen::Index ua, Eigen::Index ub,
                      double vf, double cy) {
  for (Eigen::Index u = ua; u <= ub; ++u) {
    const std::uint8_t value = level(s, static_cast<double>(u), vf, cy);
    if (value > row[u]) row[u] = value;
  }
}

/// Interval of x with a <= x c <= b, intersected into [lo, hi].
inline void clamp_linear(double c, double a, double b, double& lo, double& hi) {
  if (c > 0.0) {
    lo = std::max(lo, a / c);
    hi = std::min(hi, b / c);
  } else if (c < 0.0) {
    lo = std::max(lo, b / c);
    hi = std::min(hi, a / c);
  } else if (!(a <= 0.0 && 0.0 <= b)) {
    lo = kInf;
    hi = -kInf;
  }
}

/// The x range (possibly empty: lo > hi) where row vf meets the capsule of radius rad
/// around the segment: the two end discs and the band 0 <= t <= 1, |perpendicular| <= rad.
inline void row_span(const Segment& s, double vf, double rad, double& lo, double& hi) {
  lo = kInf;
  hi = -kInf;
  const double rr = rad * rad;
  const double e0 = vf - s.y0, e1 = vf - s.y1;
  const double h0 = rr - e0 * e0, h1 = rr - e1 * e1;
  if (h0 >= 0.0) {
    const double h = std::sqrt(h0);
    lo = std::min(lo, s.x0 - h);
    hi = std::max(hi, s.x0 + h);
  }
  if (h1 >= 0.0) {
    const double h = std::sqrt(h1);
    lo = std::min(lo, s.x1 - h);
    hi = std::max(hi, s.x1 + h);
  }
  if (s.L2 > 0.0) {
    // ex = x - x0: 0 <= ex dx + e0 dy <= L2 and |ex dy - e0 dx| <= rad L
    double blo = -kInf, bhi = kInf;
    const double rL = rad * std::sqrt(s.L2);
    clamp_linear(s.dx, -e0 * s.dy, s.L2 - e0 * s.dy, blo, bhi);
    clamp_linear(s.dy, e0 * s.dx - rL, e0 * s.dx + rL, blo, bhi);
    if (blo <= bhi) {
      lo = std::min(lo, s.x0 + blo);
      hi = std::max(hi, s.x0 + bhi);
    }
  }
}

/// x (an integer value, or +-inf, or NaN) as an index in [first, last]; NaN gives first.
inline Eigen::Index clamp_index(double x, Eigen::Index first, Eigen::Index last) {
  if (!(x >= static_cast<double>(first))) return first;
  if (x >= static_cast<double>(last)) return last;
  return static_cast<Eigen::Index>(x);
}

/// [floor(lo) - pad, ceil(hi) + pad] clipped to [first, last] (empty: a > b).
inline void to_pixels(double lo, double hi, double pad, Eigen::Index first, Eigen::Index last,
                      Eigen::Index& a, Eigen::Index& b) {
  a = clamp_index(std::floor(lo) - pad, first, last + 1);
  b = clamp_index(std::ceil(hi) + pad, first - 1, last);
}

void draw_one(const Segment& s, std::uint8_t* data, Eigen::Index H, Eigen::Index W) {
  // The twin's bounding box, clipped to the bitmap.
  Eigen::Index u0, u1, v0, v1;
  to_pixels(std::min(s.x0, s.x1) - s.r, std::max(s.x0, s.x1) + s.r, 0.0, 0, W - 1, u0, u1);
  to_pixels(std::min(s.y0, s.y1) - s.r, std::max(s.y0, s.y1) + s.r, 0.0, 0, H - 1, v0, v1);
  if (u0 > u1 || v0 > v1) return;

  const double extent =
      std::max({std::fabs(s.x0), std::fabs(s.y0), std::fabs(s.x1), std::fabs(s.y1), s.r});
  const bool spans = extent <= kSpanLimit;  // row spans are exact enough
  const bool core = spans && s.r <= 1e4;    // and the r - 1 core is too
  const double r_core = s.r - 1.0 - 1e-3;   // coverage 1 (value 255) inside
  for (Eigen::Index v = v0; v <= v1; ++v) {
    std::uint8_t* row = data + v * W;
    const double vf = static_cast<double>(v);
    const double cy = (vf - s.y0) * s.dy;
    if (!spans) {
      exact_run(s, row, u0, u1, vf, cy);
      continue;
    }
    double lo, hi;
    row_span(s, vf, s.r, lo, hi);
    if (!(lo <= hi)) continue;  // the row misses the capsule
    Eigen::Index ua, ub;
    to_pixels(lo, hi, 1.0, u0, u1, ua, ub);
    if (ua > ub) continue;
    Eigen::Index ia = ub + 1, ib = ub;  // the core run [ia, ib], empty by default
    if (core && r_core > 0.0) {
      row_span(s, vf, r_core, lo, hi);
      if (lo <= hi) {
        ia = clamp_index(std::ceil(lo), ua, ub + 1);
        ib = clamp_index(std::floor(hi), ua - 1, ub);
      }
    }
    if (ia > ib) {
      exact_run(s, row, ua, ub, vf, cy);
      continue;
    }
    exact_run(s, row, ua, ia - 1, vf, cy);
    std::fill(row + ia, row + ib + 1, std::uint8_t{255});
    exact_run(s, row, ib + 1, ub, vf, cy);
  }
}

}  // namespace

void project_to_projector(const ConstPointsMap& points_w, const Eigen::Matrix4d& T_p_w,
                          const Eigen::Matrix3d& K_p, PixelsMap pixels) {
  if (pixels.rows() != points_w.rows()) fail("pixels: must have one row per point");
  check_pose(T_p_w);
  const Intrinsics k = check_intrinsics(K_p);
  const Eigen::Matrix4d& T = T_p_w;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Eigen::Index n = points_w.rows();
  const double* p = points_w.data();
  double* out = pixels.data();
  for (Eigen::Index i = 0; i < n; ++i, p += 3, out += 2) {
    const double X = p[0], Y = p[1], Z = p[2];
    const double z = T(2, 0) * X + T(2, 1) * Y + T(2, 2) * Z + T(2, 3);
    if (!(z > kMinDepth)) {
      out[0] = nan;
      out[1] = nan;
      continue;
    }
    const double x = T(0, 0) * X + T(0, 1) * Y + T(0, 2) * Z + T(0, 3);
    const double y = T(1, 0) * X + T(1, 1) * Y + T(1, 2) * Z + T(1, 3);
    out[0] = k.fx * x / z + k.s * y / z + k.cx;
    out[1] = k.fy * y / z + k.cy;
  }
}

void draw_segments(U8Map bitmap, const ConstSegmentsMap& segments_px,
                   const ConstVectorDMap& widths_px) {
  const Eigen::Index m = segments_px.rows();
  if (widths_px.size() != m) {
    fail("widths_px: must have one entry per segment (" + std::to_string(m) + "), got " +
         std::to_string(widths_px.size()));
  }
  const Eigen::Index H = bitmap.rows(), W = bitmap.cols();
  if (H == 0 || W == 0) return;
  for (Eigen::Index i = 0; i < m; ++i) {
    const double* q = segments_px.data() + 4 * i;
    const double w = widths_px[i];
    if (!(std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]) &&
          std::isfinite(q[3]) && std::isfinite(w))) {
      continue;
    }
    Segment s;
    s.x0 = q[0];
    s.y0 = q[1];
    s.x1 = q[2];
    s.y1 = q[3];
    s.dx = s.x1 - s.x0;
    s.dy = s.y1 - s.y0;
    s.L2 = s.dx * s.dx + s.dy * s.dy;
    s.r = std::max(w, 0.0) / 2.0 + 0.5;
    draw_one(s, bitmap.data(), H, W);
  }
}

}  // namespace camproj::raster
