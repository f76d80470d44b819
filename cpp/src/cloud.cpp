// Point-cloud kernels of perception; the math is documented step by step in
// camproj/cloud.hpp. Seed §3.2 (table plane π), §3.3 (table and background removal of the
// disparity map, Mᵢᵀπ ≤ 0; histogram maximum; range threshold), §3.4 (Mahalanobis outlier
// removal with threshold T, PCA axes, p_π, x_πi = N_π × (x_i × N_π), Eq. (2) for w,
// w′ = N_π × w).
#include "camproj/cloud.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CAMPROJ_CLOUD_SSE2 1
#else
#define CAMPROJ_CLOUD_SSE2 0
#endif

namespace camproj::cloud {

namespace {

constexpr float kFloatMax = std::numeric_limits<float>::max();
constexpr float kFloatInf = std::numeric_limits<float>::infinity();

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

}  // namespace

namespace detail {

Pinhole check_pinhole(const Eigen::Matrix3d& K) {
  if (!K.allFinite()) fail("K: must be finite");
  if (K(0, 1) != 0.0 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    fail("K: must be a pinhole matrix [[fx,0,cx],[0,fy,cy],[0,0,1]]");
  }
  if (!(K(0, 0) > 0.0 && K(1, 1) > 0.0)) fail("K: fx and fy must be > 0");
  return {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
}

void check_plane(const Eigen::Vector4d& plane) {
  if (!plane.allFinite()) fail("plane: must be finite");
  const double norm = plane.head<3>().norm();
  if (!(std::fabs(norm - 1.0) <= kUnitTolerance)) {
    fail("plane: the normal [nx, ny, nz] must be a unit vector, got norm " + std::to_string(norm));
  }
  if (!(plane(3) > 0.0)) {
    fail("plane: d must be > 0 (the normal points toward the camera side; flip the plane)");
  }
}

std::vector<float> ray_coefficients(Eigen::Index count, double c, double f, double scale,
                                    double offset) {
  std::vector<float> out(static_cast<std::size_t>(count));
  for (Eigen::Index i = 0; i < count; ++i) {
    const double a = (static_cast<double>(i) - c) / f;
    out[static_cast<std::size_t>(i)] = static_cast<float>(scale * a + offset);
  }
  return out;
}

}  // namespace detail

namespace {

using detail::check_pinhole;
using detail::check_plane;
using detail::Pinhole;
using detail::ray_coefficients;
using detail::valid_depth;

void check_table_frame(const Eigen::Matrix4d& T, const Eigen::Vector4d& plane) {
  if (!T.allFinite()) fail("T_w_table: must be finite");
  if (T(3, 0) != 0.0 || T(3, 1) != 0.0 || T(3, 2) != 0.0 || T(3, 3) != 1.0) {
    fail("T_w_table: last row must be [0, 0, 0, 1]");
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(err <= 1e-5) || !(R.determinant() > 0.0)) {
    fail("T_w_table: rotation block must be orthonormal with determinant +1 (a rigid transform)");
  }
  const Eigen::Vector3d n = plane.head<3>();
  if (!(R.col(2).dot(n) >= kAxisCosTolerance)) {
    fail("T_w_table: its z axis must be the plane normal");
  }
  if (!(std::fabs(n.dot(T.topRightCorner<3, 1>()) + plane(3)) <= kOnPlaneM)) {
    fail("T_w_table: its origin must lie on the plane");
  }
}

bool finite_float(double x) { return std::fabs(x) <= static_cast<double>(kFloatMax); }

void check_params(const PreprocessParams& p) {
  if (!finite_float(p.table_margin_m)) fail("table_margin_m: must be finite");
  if (!finite_float(p.max_height_m) || !(p.max_height_m > p.table_margin_m)) {
    fail("max_height_m: must be finite and > table_margin_m");
  }
  if (!finite_float(p.workspace_x_lo) || !finite_float(p.workspace_x_hi) ||
      !(p.workspace_x_lo < p.workspace_x_hi)) {
    fail("workspace_x_m: must be finite (lo, hi) with lo < hi");
  }
  if (!finite_float(p.workspace_y_lo) || !finite_float(p.workspace_y_hi) ||
      !(p.workspace_y_lo < p.workspace_y_hi)) {
    fail("workspace_y_m: must be finite (lo, hi) with lo < hi");
  }
  if (p.histogram_bins < 1 || p.histogram_bins > kMaxHistogramBins) {
    fail("histogram_bins: must be in [1, " + std::to_string(kMaxHistogramBins) + "]");
  }
}

/// Per-call constants of the per-pixel rules of step 1, as floats.
struct PixelRule {
  float d, xc, yc, margin, max_h, x_lo, x_hi, y_lo, y_hi;
};

/// One row of step 1: the depth row, the per-column constants, this row's constants and
/// the three output rows.
struct RowIO {
  const float* z;
  const float* hA;
  const float* xA;
  const float* yA;
  float hb, xb, yb;
  float* raw;
  float* tab;
  float* bg;
};

/// Running minima / maxima of step 1: mn, mx of the nonzero table-removed values, bg_mn
/// the smallest nonzero value of the background-removed map (before rule (a)).
/// pool[0..pooled) collects the table-removed values of the pixels that can be nonzero
/// (zeros among them), the input of rule (a)'s histogram.
struct Extremes {
  float mn = kFloatInf, mx = 0.f, bg_mn = kFloatInf;
  float* pool = nullptr;
  Eigen::Index pooled = 0;
};

/// Step 1 for pixel u (scalar); every operation is one IEEE float operation, as in the
/// SSE2 lanes below and in the numpy twin.
inline void preprocess_pixel(const PixelRule& k, const RowIO& io, Eigen::Index u, Extremes& ex) {
  const float z = io.z[u];
  const bool valid = (z > 0.f) & (z <= kFloatMax);
  const float disp = 1.f / z;
  const float h = z * (io.hA[u] + io.hb) + k.d;
  const float xt = z * (io.xA[u] + io.xb) - k.xc;
  const float yt = z * (io.yA[u] + io.yb) - k.yc;
  const bool keep = valid & (h > k.margin);
  const bool inside =
      (xt >= k.x_lo) & (xt <= k.x_hi) & (yt >= k.y_lo) & (yt <= k.y_hi) & (h <= k.max_h);
  const float tv = keep ? disp : 0.f;
  io.raw[u] = valid ? disp : 0.f;
  io.tab[u] = tv;
  io.bg[u] = inside ? tv : 0.f;
  const float lo = keep ? disp : kFloatInf;
  const float lo_bg = keep && inside ? disp : kFloatInf;
  ex.mn = lo < ex.mn ? lo : ex.mn;
  ex.mx = tv > ex.mx ? tv : ex.mx;
  ex.bg_mn = lo_bg < ex.bg_mn ? lo_bg : ex.bg_mn;
  if (keep) ex.pool[ex.pooled++] = disp;
}

/// Step 1 for a row.
void preprocess_row(const PixelRule& k, const RowIO& io, Eigen::Index W, Extremes& ex) {
  Eigen::Index u = 0;
#if CAMPROJ_CLOUD_SSE2
  const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.f), fmax = _mm_set1_ps(kFloatMax),
               inf = _mm_set1_ps(kFloatInf);
  const __m128 d = _mm_set1_ps(k.d), xc = _mm_set1_ps(k.xc), yc = _mm_set1_ps(k.yc),
               margin = _mm_set1_ps(k.margin), max_h = _mm_set1_ps(k.max_h),
               x_lo = _mm_set1_ps(k.x_lo), x_hi = _mm_set1_ps(k.x_hi), y_lo = _mm_set1_ps(k.y_lo),
               y_hi = _mm_set1_ps(k.y_hi);
  const __m128 hb = _mm_set1_ps(io.hb), xb = _mm_set1_ps(io.xb), yb = _mm_set1_ps(io.yb);
  __m128 vmn = inf, vmx = zero, vbg = inf;
  for (; u + 4 <= W; u += 4) {
    const __m128 z = _mm_loadu_ps(io.z + u);
    const __m128 valid = _mm_and_ps(_mm_cmpgt_ps(z, zero), _mm_cmple_ps(z, fmax));
    const __m128 disp = _mm_div_ps(one, z);
    const __m128 h = _mm_add_ps(_mm_mul_ps(z, _mm_add_ps(_mm_loadu_ps(io.hA + u), hb)), d);
    const __m128 keep = _mm_and_ps(valid, _mm_cmpgt_ps(h, margin));
    _mm_storeu_ps(io.raw + u, _mm_and_ps(valid, disp));
    if (_mm_movemask_ps(keep) == 0) {  // table or holes only (most of the image)
      _mm_storeu_ps(io.tab + u, zero);
      _mm_storeu_ps(io.bg + u, zero);
      continue;
    }
    const __m128 xt = _mm_sub_ps(_mm_mul_ps(z, _mm_add_ps(_mm_loadu_ps(io.xA + u), xb)), xc);
    const __m128 yt = _mm_sub_ps(_mm_mul_ps(z, _mm_add_ps(_mm_loadu_ps(io.yA + u), yb)), yc);
    const __m128 inside =
        _mm_and_ps(_mm_and_ps(_mm_and_ps(_mm_cmpge_ps(xt, x_lo), _mm_cmple_ps(xt, x_hi)),
                              _mm_and_ps(_mm_cmpge_ps(yt, y_lo), _mm_cmple_ps(yt, y_hi))),
                   _mm_cmple_ps(h, max_h));
    const __m128 tv = _mm_and_ps(keep, disp);
    const __m128 in_keep = _mm_and_ps(inside, keep);
    _mm_storeu_ps(io.tab + u, tv);
    _mm_storeu_ps(io.bg + u, _mm_and_ps(in_keep, disp));
    vmn = _mm_min_ps(vmn, _mm_or_ps(tv, _mm_andnot_ps(keep, inf)));
    vmx = _mm_max_ps(vmx, tv);
    vbg = _mm_min_ps(vbg, _mm_or_ps(_mm_and_ps(in_keep, disp), _mm_andnot_ps(in_keep, inf)));
    _mm_storeu_ps(ex.pool + ex.pooled, tv);
    ex.pooled += 4;
  }
  alignas(16) float lanes_mn[4], lanes_mx[4], lanes_bg[4];
  _mm_store_ps(lanes_mn, vmn);
  _mm_store_ps(lanes_mx, vmx);
  _mm_store_ps(lanes_bg, vbg);
  for (int i = 0; i < 4; ++i) {
    ex.mn = lanes_mn[i] < ex.mn ? lanes_mn[i] : ex.mn;
    ex.mx = lanes_mx[i] > ex.mx ? lanes_mx[i] : ex.mx;
    ex.bg_mn = lanes_bg[i] < ex.bg_mn ? lanes_bg[i] : ex.bg_mn;
  }
#endif
  for (; u < W; ++u) preprocess_pixel(k, io, u, ex);
}

/// Rule (a): first fullest bin of the histogram of the nonzero values of pool[0..size)
/// (values in [mn, mx], or 0), its upper edge, and whether it lies beyond the workspace.
BackgroundCut histogram_cut(const float* pool, Eigen::Index size, float mn_f, float mx_f, int bins,
                            double dmin) {
  BackgroundCut cut;
  cut.workspace_min_disparity = dmin;
  if (!(mn_f <= mx_f)) return cut;  // no nonzero pixel (mn = +inf, mx = 0)
  const double mn = mn_f, mx = mx_f;
  if (mx > mn) {
    // Bin b of the histogram is slot b + 1 of eight interleaved sub-histograms (breaking
    // the store-to-load chains of runs of equal bins); slot 0 takes the zeros of a chunk
    // with some nonzero value.
    const std::size_t slots = static_cast<std::size_t>(bins) + 1;
    std::vector<std::int32_t> sub(8 * slots, 0);
    std::int32_t* h0 = sub.data();
    const double scale = static_cast<double>(bins) / (mx - mn);
    const int last = bins - 1;
    Eigen::Index i = 0;
#if CAMPROJ_CLOUD_SSE2
    const __m128 zero = _mm_setzero_ps();
    const __m128d vmn = _mm_set1_pd(mn), vscale = _mm_set1_pd(scale);
    const __m128i vlast = _mm_set1_epi32(last), vone = _mm_set1_epi32(1);
    const __m128i lane_base = _mm_set_epi32(
        static_cast<int>(3 * slots), static_cast<int>(2 * slots), static_cast<int>(slots), 0);
    // slots of four values: lane q into sub-histogram q (+ 4 for the second four), slot
    // min(idx, last) + 1, slot 0 for a zero
    const __m128i second = _mm_set1_epi32(static_cast<int>(4 * slots));
    auto slots4 = [&](__m128 a) {
      const __m128i lo = _mm_cvttpd_epi32(_mm_mul_pd(_mm_sub_pd(_mm_cvtps_pd(a), vmn), vscale));
      const __m128i hi =
          _mm_cvttpd_epi32(_mm_mul_pd(_mm_sub_pd(_mm_cvtps_pd(_mm_movehl_ps(a, a)), vmn), vscale));
      __m128i idx = _mm_unpacklo_epi64(lo, hi);  // >= 0 for the nonzero values (>= mn)
      const __m128i over = _mm_cmpgt_epi32(idx, vlast);
      idx = _mm_or_si128(_mm_and_si128(over, vlast), _mm_andnot_si128(over, idx));
      const __m128i nzm = _mm_castps_si128(_mm_cmpneq_ps(a, zero));
      return _mm_add_epi32(_mm_and_si128(_mm_add_epi32(idx, vone), nzm), lane_base);
    };
    alignas(16) std::int32_t sl[8];
    for (; i + 8 <= size; i += 8) {  // skip runs of zeros eight at a time
      const __m128 a = _mm_loadu_ps(pool + i), b = _mm_loadu_ps(pool + i + 4);
      if (_mm_movemask_ps(_mm_or_ps(_mm_cmpneq_ps(a, zero), _mm_cmpneq_ps(b, zero))) == 0) {
        continue;
      }
      _mm_store_si128(reinterpret_cast<__m128i*>(sl), slots4(a));
      _mm_store_si128(reinterpret_cast<__m128i*>(sl + 4), _mm_add_epi32(slots4(b), second));
      for (int j = 0; j < 8; ++j) ++h0[sl[j]];
    }
#endif
    for (; i < size; ++i) {
      if (pool[i] == 0.f) continue;
      const int idx = static_cast<int>((static_cast<double>(pool[i]) - mn) * scale);  // >= 0
      ++h0[static_cast<std::size_t>(std::min(idx, last) + 1)];
    }
    std::vector<std::int64_t> hist(static_cast<std::size_t>(bins), 0);
    for (std::size_t b = 0; b < static_cast<std::size_t>(bins); ++b) {
      for (std::size_t q = 0; q < 8; ++q) hist[b] += h0[q * slots + b + 1];
    }
    cut.peak_bin = static_cast<int>(std::max_element(hist.begin(), hist.end()) - hist.begin());
    cut.peak_upper_edge = mn + static_cast<double>(cut.peak_bin + 1) * (mx - mn) / bins;
  } else {
    cut.peak_bin = 0;
    cut.peak_upper_edge = mx;
  }
  cut.applied = cut.peak_upper_edge < dmin;
  return cut;
}

/// Rule (a)'s removal: bg[i] = 0 where double(bg[i]) <= e. A float v satisfies that
/// exactly when v <= ef, the largest float not above e; zeros stay zeros.
void cut_below(float* bg, Eigen::Index size, double e) {
  float ef = static_cast<float>(e);
  if (static_cast<double>(ef) > e) ef = std::nextafter(ef, -kFloatInf);
  Eigen::Index i = 0;
#if CAMPROJ_CLOUD_SSE2
  const __m128 t = _mm_set1_ps(ef);
  for (; i + 4 <= size; i += 4) {
    const __m128 v = _mm_loadu_ps(bg + i);
    _mm_storeu_ps(bg + i, _mm_andnot_ps(_mm_cmple_ps(v, t), v));
  }
#endif
  for (; i < size; ++i) {
    if (bg[i] <= ef) bg[i] = 0.f;
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------
// 1. preprocess_disparity

BackgroundCut preprocess_disparity(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                                   const Eigen::Vector4d& plane, const Eigen::Matrix4d& T_w_table,
                                   const PreprocessParams& params, FMap disparity_raw,
                                   FMap disparity_table_removed,
                                   FMap disparity_background_removed) {
  const Eigen::Index H = depth_m.rows(), W = depth_m.cols();
  if (H < 1 || W < 1) fail("depth_m: must not be empty");
  for (const FMap* m : {&disparity_raw, &disparity_table_removed, &disparity_background_removed}) {
    if (m->rows() != H || m->cols() != W) fail("disparity outputs: must have depth_m's shape");
  }
  const Pinhole k = check_pinhole(K);
  check_plane(plane);
  check_table_frame(T_w_table, plane);
  check_params(params);

  const Eigen::Matrix3d R = T_w_table.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T_w_table.topRightCorner<3, 1>();
  const double nx = plane(0), ny = plane(1), nz = plane(2), d = plane(3);
  // p_table = R^T (X - t): column k of R against X, minus (R^T t)_k, written out.
  const double rtt0 = R(0, 0) * t(0) + R(1, 0) * t(1) + R(2, 0) * t(2);
  const double rtt1 = R(0, 1) * t(0) + R(1, 1) * t(1) + R(2, 1) * t(2);
  const std::vector<float> hA = ray_coefficients(W, k.cx, k.fx, nx, 0.0);
  const std::vector<float> hB = ray_coefficients(H, k.cy, k.fy, ny, nz);
  const std::vector<float> xA = ray_coefficients(W, k.cx, k.fx, R(0, 0), 0.0);
  const std::vector<float> xB = ray_coefficients(H, k.cy, k.fy, R(1, 0), R(2, 0));
  const std::vector<float> yA = ray_coefficients(W, k.cx, k.fx, R(0, 1), 0.0);
  const std::vector<float> yB = ray_coefficients(H, k.cy, k.fy, R(1, 1), R(2, 1));
  // Pass 1: raw, table rule, rule (b); min / max of the table-removed values.
  PixelRule rule;
  rule.d = static_cast<float>(d);
  rule.xc = static_cast<float>(rtt0);
  rule.yc = static_cast<float>(rtt1);
  rule.margin = static_cast<float>(params.table_margin_m);
  rule.max_h = static_cast<float>(params.max_height_m);
  rule.x_lo = static_cast<float>(params.workspace_x_lo);
  rule.x_hi = static_cast<float>(params.workspace_x_hi);
  rule.y_lo = static_cast<float>(params.workspace_y_lo);
  rule.y_hi = static_cast<float>(params.workspace_y_hi);
  // The pool (one value per pixel at most) lives in a per-thread buffer kept between
  // calls, like segment_regions' mask.
  thread_local std::vector<float> pool;
  pool.resize(static_cast<std::size_t>(H * W));
  Extremes ex;
  ex.pool = pool.data();
  for (Eigen::Index v = 0; v < H; ++v) {
    const std::size_t iv = static_cast<std::size_t>(v);
    RowIO io{depth_m.data() + v * W,
             hA.data(),
             xA.data(),
             yA.data(),
             hB[iv],
             xB[iv],
             yB[iv],
             disparity_raw.data() + v * W,
             disparity_table_removed.data() + v * W,
             disparity_background_removed.data() + v * W};
    preprocess_row(rule, io, W, ex);
  }

  // Rule (a): the smallest disparity of the workspace box, from its 8 corners.
  double zmax = -std::numeric_limits<double>::infinity();
  for (const double x : {params.workspace_x_lo, params.workspace_x_hi}) {
    for (const double y : {params.workspace_y_lo, params.workspace_y_hi}) {
      for (const double z : {0.0, params.max_height_m}) {
        const double zc = R(2, 0) * x + R(2, 1) * y + R(2, 2) * z + t(2);
        zmax = std::max(zmax, zc);
      }
    }
  }
  const double dmin = zmax > 0.0 ? 1.0 / zmax : std::numeric_limits<double>::infinity();
  const BackgroundCut cut =
      histogram_cut(ex.pool, ex.pooled, ex.mn, ex.mx, params.histogram_bins, dmin);
  // Rule (a)'s removal; nothing to remove when every nonzero value lies above the edge.
  if (cut.applied && static_cast<double>(ex.bg_mn) <= cut.peak_upper_edge) {
    cut_below(disparity_background_removed.data(), H * W, cut.peak_upper_edge);
  }
  return cut;
}

// ---------------------------------------------------------------------------------------
// 2. segment_regions

namespace {

/// Calls f(&lab[r, c], r, c, l) for every nonzero label l = lab[r, c] of the rows x cols
/// image at lab (row stride `stride` elements), in raster order; visits only the rows
/// flagged in row_on and skips zeros eight at a time.
template <class F>
void for_labelled(std::int32_t* lab, Eigen::Index rows, Eigen::Index cols, Eigen::Index stride,
                  const std::vector<std::uint8_t>& row_on, F&& f) {
  for (Eigen::Index r = 0; r < rows; ++r) {
    if (!row_on[static_cast<std::size_t>(r)]) continue;
    std::int32_t* row = lab + r * stride;
    Eigen::Index c = 0;
#if CAMPROJ_CLOUD_SSE2
    for (; c + 8 <= cols; c += 8) {
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + c));
      const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + c + 4));
      const __m128i zero = _mm_setzero_si128();
      unsigned bits = static_cast<unsigned>(
          (~_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(a, zero))) & 0xF) |
          ((~_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(b, zero))) & 0xF) << 4));
      for (Eigen::Index j = c; bits != 0; ++j, bits >>= 1) {
        if (bits & 1u) f(row + j, r, j, row[j]);
      }
    }
#endif
    for (; c < cols; ++c) {
      if (row[c] != 0) f(row + c, r, c, row[c]);
    }
  }
}

}  // namespace

int segment_regions(const ConstU8Map& saliency_mask, const ConstFMap& disparity, int min_area_px,
                    I32Map labels) {
  const Eigen::Index h = saliency_mask.rows(), w = saliency_mask.cols();
  const Eigen::Index H = disparity.rows(), W = disparity.cols();
  if (h < 1 || w < 1) fail("saliency_mask: must not be empty");
  if (H < 1 || W < 1) fail("disparity: must not be empty");
  if (H % h != 0 || W % w != 0 || H / h != W / w) {
    fail("saliency_mask: (h, w) must divide disparity's (H, W) by one integer factor k");
  }
  if (labels.rows() != H || labels.cols() != W) fail("labels: must have disparity's shape");
  if (min_area_px < 0) fail("min_area_px: must be >= 0");
  if (H > std::numeric_limits<int>::max() / W) fail("disparity: too large");
  const Eigen::Index k = H / h;
  std::int32_t* out = labels.data();

  // The region pixels lie inside the bounding box of the saliency mask: label only that
  // window (rows v0..v1, columns u0..u1 of the full image) and zero the rest.
  Eigen::Index r0 = h, r1 = 0, c0 = w, c1 = 0;
  for (Eigen::Index r = 0; r < h; ++r) {
    const std::uint8_t* s = saliency_mask.data() + r * w;
    for (Eigen::Index c = 0; c < w; ++c) {
      if (s[c] != 0) {
        r0 = std::min(r0, r);
        r1 = r + 1;
        c0 = std::min(c0, c);
        c1 = std::max(c1, c + 1);
      }
    }
  }
  if (r1 == 0) {  // empty saliency mask
    std::fill(out, out + H * W, 0);
    return 0;
  }
  const Eigen::Index v0 = r0 * k, v1 = r1 * k, u0 = c0 * k, u1 = c1 * k;
  const Eigen::Index rows = v1 - v0, cols = u1 - u0;
  std::fill(out, out + v0 * W, 0);
  std::fill(out + v1 * W, out + H * W, 0);
  for (Eigen::Index v = v0; v < v1; ++v) {
    std::fill(out + v * W, out + v * W + u0, 0);
    std::fill(out + v * W + u1, out + (v + 1) * W, 0);
  }

  // Region pixels of the window: the saliency mask upsampled (nearest) and a positive
  // disparity. Rows whose upsampled mask is empty are flagged and skipped after the
  // labelling. The mask lives in a per-thread scratch buffer kept between calls: a fresh
  // 300 kB allocation per frame costs page faults (and an munmap) worth more than its
  // filling.
  thread_local std::vector<std::uint8_t> scratch;
  scratch.resize(static_cast<std::size_t>(rows * cols));
  cv::Mat mask(static_cast<int>(rows), static_cast<int>(cols), CV_8U, scratch.data());
  std::vector<std::uint8_t> up(static_cast<std::size_t>(cols));
  std::vector<std::uint8_t> row_on(static_cast<std::size_t>(rows), 0);
  bool up_any = false;
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index v = v0 + r;
    if (v % k == 0) {  // expand saliency row v / k over columns c0..c1 (v0 is a multiple of k)
      const std::uint8_t* s = saliency_mask.data() + (v / k) * w;
      up_any = false;
      for (Eigen::Index c = c0; c < c1; ++c) {
        const std::uint8_t on = s[c] != 0 ? 1 : 0;
        up_any |= on != 0;
        std::fill(up.data() + (c - c0) * k, up.data() + (c - c0 + 1) * k, on);
      }
    }
    std::uint8_t* m = mask.ptr<std::uint8_t>(static_cast<int>(r));
    if (!up_any) {
      std::fill(m, m + cols, std::uint8_t{0});
      continue;
    }
    row_on[static_cast<std::size_t>(r)] = 1;
    const float* dp = disparity.data() + v * W + u0;
    const std::uint8_t* upp = up.data();
    Eigen::Index u = 0;
#if CAMPROJ_CLOUD_SSE2
    const __m128 zero = _mm_setzero_ps();
    for (; u + 16 <= cols; u += 16) {
      const __m128i q0 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u), zero));
      const __m128i q1 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u + 4), zero));
      const __m128i q2 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u + 8), zero));
      const __m128i q3 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u + 12), zero));
      const __m128i q = _mm_packs_epi16(_mm_packs_epi32(q0, q1), _mm_packs_epi32(q2, q3));
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(upp + u));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(m + u), _mm_and_si128(a, q));
    }
#endif
    for (; u < cols; ++u) m[u] = static_cast<std::uint8_t>(upp[u] & (dp[u] > 0.f ? 1 : 0));
  }

  // Labelling straight into the window of the caller's buffer (OpenCV keeps a Mat of the
  // right size and type, and honours its row step).
  std::int32_t* win = out + v0 * W + u0;
  const std::size_t step = static_cast<std::size_t>(W) * sizeof(std::int32_t);
  cv::Mat lab(static_cast<int>(rows), static_cast<int>(cols), CV_32S, win, step);
  const int n_cv = cv::connectedComponents(mask, lab, 8, CV_32S);
  if (lab.data != reinterpret_cast<uchar*>(win)) {  // never expected; stay correct anyway
    lab.copyTo(cv::Mat(static_cast<int>(rows), static_cast<int>(cols), CV_32S, win, step));
  }

  // Areas and first pixels (raster order of the window = raster order of the image) of
  // OpenCV's components.
  const std::size_t nc = static_cast<std::size_t>(std::max(n_cv, 1));
  std::vector<std::int64_t> area(nc, 0), first(nc, -1);
  for_labelled(win, rows, cols, W, row_on,
               [&](std::int32_t*, Eigen::Index r, Eigen::Index c, std::int32_t l) {
                 if (area[static_cast<std::size_t>(l)]++ == 0) {
                   first[static_cast<std::size_t>(l)] = r * cols + c;
                 }
               });
  std::vector<std::pair<std::int64_t, std::int32_t>> kept;  // (first pixel, OpenCV label)
  for (std::size_t l = 1; l < nc; ++l) {
    if (area[l] > 0 && area[l] >= min_area_px) {
      kept.emplace_back(first[l], static_cast<std::int32_t>(l));
    }
  }
  std::sort(kept.begin(), kept.end());
  std::vector<std::int32_t> lut(nc, 0);
  for (std::size_t i = 0; i < kept.size(); ++i) {
    lut[static_cast<std::size_t>(kept[i].second)] = static_cast<std::int32_t>(i + 1);
  }
  const std::int32_t* lp = lut.data();
  for_labelled(win, rows, cols, W, row_on,
               [&](std::int32_t* px, Eigen::Index, Eigen::Index, std::int32_t l) { *px = lp[l]; });
  return static_cast<int>(kept.size());
}

// ---------------------------------------------------------------------------------------
// 3. region_points

void scan_region_points(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                        const ConstI32Map& labels, int n, I64Map offsets, RegionScan& scan) {
  const Eigen::Index H = depth_m.rows(), W = depth_m.cols();
  if (labels.rows() != H || labels.cols() != W) fail("labels: must have depth_m's shape");
  if (n < 0) fail("n: must be >= 0");
  if (offsets.size() != static_cast<Eigen::Index>(n) + 1) fail("offsets: must have n + 1 entries");
  const Pinhole k = check_pinhole(K);
  const std::vector<float> a = ray_coefficients(W, k.cx, k.fx, 1.0, 0.0);
  const std::vector<float> b = ray_coefficients(H, k.cy, k.fy, 1.0, 0.0);
  std::int64_t* cnt = offsets.data();  // counts in offsets[1..n], then the prefix sum
  std::fill(cnt, cnt + n + 1, 0);
  const std::uint32_t un = static_cast<std::uint32_t>(n);
  // Grown by chunks, written through raw pointers (at most 32 points per step below).
  std::size_t m = 0;
  auto reserve = [&](std::size_t need) {
    if (scan.label.size() < need) {
      const std::size_t size = std::max(need, 2 * scan.label.size());
      scan.label.resize(size);
      scan.xyz.resize(3 * size + 1);
    }
  };
  bool bad = false;
  for (Eigen::Index v = 0; v < H && !bad; ++v) {
    const std::int32_t* row = labels.data() + v * W;
    const float* zr = depth_m.data() + v * W;
    const float bv = b[static_cast<std::size_t>(v)];
    Eigen::Index c = 0;
    while (c < W) {
#if CAMPROJ_CLOUD_SSE2
      if (c + 32 <= W) {  // skip 32 zeros at once
        const __m128i* q = reinterpret_cast<const __m128i*>(row + c);
        const __m128i o = _mm_or_si128(
            _mm_or_si128(_mm_or_si128(_mm_loadu_si128(q), _mm_loadu_si128(q + 1)),
                         _mm_or_si128(_mm_loadu_si128(q + 2), _mm_loadu_si128(q + 3))),
            _mm_or_si128(_mm_or_si128(_mm_loadu_si128(q + 4), _mm_loadu_si128(q + 5)),
                         _mm_or_si128(_mm_loadu_si128(q + 6), _mm_loadu_si128(q + 7))));
        if (_mm_movemask_epi8(_mm_cmpeq_epi32(o, _mm_setzero_si128())) == 0xFFFF) {
          c += 32;
          continue;
        }
      }
#endif
      const Eigen::Index end = std::min(c + 32, W);
      reserve(m + 32 + 1);  // + 1: the overlapping 4-float stores below write one past
      std::int32_t* lo = scan.label.data();
      float* xyz = scan.xyz.data();
#if CAMPROJ_CLOUD_SSE2
      // Four pixels at a time: the common case (one label, all depths valid) in lanes.
      const __m128i vn = _mm_set1_epi32(n), izero = _mm_setzero_si128();
      const __m128 fzero = _mm_setzero_ps(), fmax = _mm_set1_ps(kFloatMax), vb = _mm_set1_ps(bv);
      for (; c + 4 <= end; c += 4) {
        const __m128i L = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + c));
        const __m128i nz = _mm_xor_si128(_mm_cmpeq_epi32(L, izero), _mm_set1_epi32(-1));
        if (_mm_movemask_epi8(nz) == 0) continue;
        const __m128i out_of_range =
            _mm_or_si128(_mm_cmplt_epi32(L, izero), _mm_cmpgt_epi32(L, vn));
        if (_mm_movemask_epi8(out_of_range) != 0) {
          bad = true;
          break;
        }
        const __m128 Z = _mm_loadu_ps(zr + c);
        const __m128 valid = _mm_and_ps(_mm_cmpgt_ps(Z, fzero), _mm_cmple_ps(Z, fmax));
        const int sel = _mm_movemask_ps(_mm_and_ps(valid, _mm_castsi128_ps(nz)));
        const std::int32_t l0 = row[c];
        const bool same = _mm_movemask_epi8(_mm_cmpeq_epi32(L, _mm_set1_epi32(l0))) == 0xFFFF;
        if (sel == 0xF && same) {
          const __m128 X = _mm_mul_ps(Z, _mm_loadu_ps(a.data() + c));
          const __m128 Y = _mm_mul_ps(Z, vb);
          // rows (x_i, y_i, z_i, *) of the transposed lanes, stored overlapping
          const __m128 xy_lo = _mm_unpacklo_ps(X, Y), xy_hi = _mm_unpackhi_ps(X, Y);
          const __m128 zz_lo = _mm_unpacklo_ps(Z, Z), zz_hi = _mm_unpackhi_ps(Z, Z);
          float* o = xyz + 3 * m;
          _mm_storeu_ps(o, _mm_movelh_ps(xy_lo, zz_lo));
          _mm_storeu_ps(o + 3, _mm_movehl_ps(_mm_shuffle_ps(zz_lo, zz_lo, 0xEE), xy_lo));
          _mm_storeu_ps(o + 6, _mm_movelh_ps(xy_hi, zz_hi));
          _mm_storeu_ps(o + 9, _mm_movehl_ps(_mm_shuffle_ps(zz_hi, zz_hi, 0xEE), xy_hi));
          _mm_storeu_si128(reinterpret_cast<__m128i*>(lo + m), L);
          cnt[l0] += 4;
          m += 4;
          continue;
        }
        for (int j = 0; j < 4; ++j) {
          if (!((sel >> j) & 1)) continue;
          const Eigen::Index cj = c + j;
          const std::int32_t l = row[cj];
          const float z = zr[cj];
          ++cnt[l];
          lo[m] = l;
          xyz[3 * m] = z * a[static_cast<std::size_t>(cj)];
          xyz[3 * m + 1] = z * bv;
          xyz[3 * m + 2] = z;
          ++m;
        }
      }
      if (bad) break;
#endif
      for (; c < end; ++c) {
        const std::int32_t l = row[c];
        if (l == 0) continue;
        if (static_cast<std::uint32_t>(l) > un) {
          bad = true;
          break;
        }
        const float z = zr[c];
        if (!valid_depth(z)) continue;
        ++cnt[l];
        lo[m] = l;
        xyz[3 * m] = z * a[static_cast<std::size_t>(c)];
        xyz[3 * m + 1] = z * bv;
        xyz[3 * m + 2] = z;
        ++m;
      }
      if (bad) break;
    }
  }
  if (bad) fail("labels: must lie in [0, n] (n = " + std::to_string(n) + ")");
  scan.count = static_cast<Eigen::Index>(m);
  for (int i = 1; i <= n; ++i) cnt[i] += cnt[i - 1];
}

void fill_region_points(const ConstI64Map& offsets, const RegionScan& scan, PointsMap points) {
  const Eigen::Index n1 = offsets.size();
  const Eigen::Index N = scan.count;
  if (n1 < 1 || offsets(0) != 0 || offsets(n1 - 1) != N || points.rows() != N ||
      static_cast<Eigen::Index>(scan.label.size()) < N) {
    fail("offsets: must start at 0 and end at the number of scanned points");
  }
  std::vector<std::int64_t> cursor(offsets.data(), offsets.data() + n1 - 1);  // cursor[l-1]
  const std::int32_t* lp = scan.label.data();
  const float* xyz = scan.xyz.data();
  float* out = points.data();
  for (Eigen::Index j = 0; j < N;) {  // runs of one label (row segments of a region)
    const std::int32_t l = lp[j];
    Eigen::Index e = j + 1;
    while (e < N && lp[e] == l) ++e;
    if (l < 1 || l >= n1) fail("fill_region_points: a label outside the offsets");
    std::int64_t& c = cursor[static_cast<std::size_t>(l - 1)];
    if (c + (e - j) > offsets(l)) fail("fill_region_points: the offsets disagree with the scan");
    std::copy(xyz + 3 * j, xyz + 3 * e, out + 3 * c);
    c += e - j;
    j = e;
  }
}

// ---------------------------------------------------------------------------------------
// 4. object_frames

namespace {

/// Moments of a set of points about a shift s (the first point), for a well-conditioned
/// covariance: S1 = Σ (p - s), S2 = Σ (p - s)(p - s)^T (upper triangle).
struct Moments {
  double s1[3] = {0, 0, 0};
  double s2[6] = {0, 0, 0, 0, 0, 0};  // xx, xy, xz, yy, yz, zz
  std::int64_t m = 0;

  void add(double x, double y, double z) {
    s1[0] += x;
    s1[1] += y;
    s1[2] += z;
    s2[0] += x * x;
    s2[1] += x * y;
    s2[2] += x * z;
    s2[3] += y * y;
    s2[4] += y * z;
    s2[5] += z * z;
    ++m;
  }
  void subtract(const Moments& o) {
    for (int i = 0; i < 3; ++i) s1[i] -= o.s1[i];
    for (int i = 0; i < 6; ++i) s2[i] -= o.s2[i];
    m -= o.m;
  }
  Eigen::Vector3d mean_offset() const {
    return Eigen::Vector3d(s1[0], s1[1], s1[2]) / static_cast<double>(m);
  }
  Eigen::Matrix3d covariance() const {
    const double im = 1.0 / static_cast<double>(m);
    const Eigen::Vector3d mu = mean_offset();
    Eigen::Matrix3d c;
    c(0, 0) = s2[0] * im - mu(0) * mu(0);
    c(0, 1) = s2[1] * im - mu(0) * mu(1);
    c(0, 2) = s2[2] * im - mu(0) * mu(2);
    c(1, 1) = s2[3] * im - mu(1) * mu(1);
    c(1, 2) = s2[4] * im - mu(1) * mu(2);
    c(2, 2) = s2[5] * im - mu(2) * mu(2);
    c(1, 0) = c(0, 1);
    c(2, 0) = c(0, 2);
    c(2, 1) = c(1, 2);
    return c;
  }
};

/// Moments of the m points at p0 about the shift s.
Moments accumulate(const float* p0, std::int64_t m, double sx, double sy, double sz) {
  Moments mo;
  mo.m = m;
  std::int64_t j = 0;
#if CAMPROJ_CLOUD_SSE2
  // (x, y) in one register, z broadcast: (xx, xy) = A * (x, x), (xz, yz) = A * (z, z),
  // (yy, zz) = (y, z)^2.
  const __m128d sxy = _mm_set_pd(sy, sx);
  __m128d s1xy = _mm_setzero_pd(), s1z = _mm_setzero_pd(), xx_xy = _mm_setzero_pd(),
          xz_yz = _mm_setzero_pd(), yy_zz = _mm_setzero_pd();
  for (; j < m; ++j) {
    const float* p = p0 + 3 * j;
    const __m128d A = _mm_sub_pd(_mm_set_pd(p[1], p[0]), sxy);
    const __m128d Z = _mm_set1_pd(static_cast<double>(p[2]) - sz);
    const __m128d YZ = _mm_shuffle_pd(A, Z, 1);
    s1xy = _mm_add_pd(s1xy, A);
    s1z = _mm_add_pd(s1z, Z);
    xx_xy = _mm_add_pd(xx_xy, _mm_mul_pd(A, _mm_unpacklo_pd(A, A)));
    xz_yz = _mm_add_pd(xz_yz, _mm_mul_pd(A, Z));
    yy_zz = _mm_add_pd(yy_zz, _mm_mul_pd(YZ, YZ));
  }
  alignas(16) double t[2];
  _mm_store_pd(t, s1xy);
  mo.s1[0] = t[0];
  mo.s1[1] = t[1];
  _mm_store_pd(t, s1z);
  mo.s1[2] = t[0];
  _mm_store_pd(t, xx_xy);
  mo.s2[0] = t[0];
  mo.s2[1] = t[1];
  _mm_store_pd(t, xz_yz);
  mo.s2[2] = t[0];
  mo.s2[4] = t[1];
  _mm_store_pd(t, yy_zz);
  mo.s2[3] = t[0];
  mo.s2[5] = t[1];
#else
  for (; j < m; ++j) {
    const float* p = p0 + 3 * j;
    mo.add(p[0] - sx, p[1] - sy, p[2] - sz);
  }
  mo.m = m;
#endif
  return mo;
}

void write_row(DMap& m, Eigen::Index i, const Eigen::Vector3d& x) {
  m(i, 0) = x(0);
  m(i, 1) = x(1);
  m(i, 2) = x(2);
}

}  // namespace

void object_frames(const ConstPointsMap& points, const ConstI64Map& offsets,
                   const Eigen::Vector4d& plane, const FrameParams& params, ObjectFramesOut& out) {
  const Eigen::Index n1 = offsets.size();
  if (n1 < 1) fail("offsets: must have n + 1 >= 1 entries");
  const Eigen::Index n = n1 - 1;
  const std::int64_t N = points.rows();
  for (Eigen::Index i = 0; i < n1; ++i) {
    if (offsets(i) < 0 || offsets(i) > N) {
      fail("offsets: must lie in [0, N] (N = " + std::to_string(N) + " points)");
    }
    if (i > 0 && offsets(i) < offsets(i - 1)) fail("offsets: must be non-decreasing");
  }
  check_plane(plane);
  if (!(params.mahalanobis_T > 0.0 && std::isfinite(params.mahalanobis_T))) {
    fail("mahalanobis_T: must be finite and > 0");
  }
  if (params.min_points < 1) fail("min_points: must be >= 1");
  for (const DMap* m : {&out.mean, &out.axes, &out.eigenvalues, &out.p_pi, &out.x_pi1, &out.x_pi2,
                        &out.w, &out.w_prime, &out.extent_m}) {
    if (m->rows() != n) fail("object_frames outputs: must have n rows");
  }
  if (out.inliers.size() != n || out.valid.size() != n) fail("object_frames outputs: n rows");

  const Eigen::Vector3d N_pi = plane.head<3>();
  const double d = plane(3);
  const double T2 = params.mahalanobis_T * params.mahalanobis_T;
  const float* P = points.data();
  std::vector<std::uint8_t> inlier;

  for (Eigen::Index r = 0; r < n; ++r) {
    const std::int64_t b = offsets(r), e = offsets(r + 1), m = e - b;
    out.mean.row(r).setZero();
    out.axes.row(r).setZero();
    out.eigenvalues.row(r).setZero();
    out.p_pi.row(r).setZero();
    out.x_pi1.row(r).setZero();
    out.x_pi2.row(r).setZero();
    out.w.row(r).setZero();
    out.w_prime.row(r).setZero();
    out.extent_m.row(r).setZero();
    out.inliers(r) = 0;
    out.valid(r) = false;
    if (m == 0) continue;
    const float* p0 = P + 3 * b;
    const double sx = p0[0], sy = p0[1], sz = p0[2];

    // Mahalanobis distance to O (seed §3.4), one pass.
    const Moments all = accumulate(p0, m, sx, sy, sz);
    if (!(std::isfinite(all.s1[0] + all.s1[1] + all.s1[2]) &&
          std::isfinite(all.s2[0] + all.s2[3] + all.s2[5]))) {
      fail("points: must be finite (region " + std::to_string(r + 1) + ")");
    }
    const Eigen::Vector3d mu = all.mean_offset();
    Eigen::Matrix3d cov = all.covariance();
    cov.diagonal().array() += kRidgeRel * cov.trace() / 3.0 + kRidgeAbs;
    const Eigen::Matrix3d ic = cov.inverse();
    const double i00 = ic(0, 0), i11 = ic(1, 1), i22 = ic(2, 2);
    const double i01 = 2.0 * ic(0, 1), i02 = 2.0 * ic(0, 2), i12 = 2.0 * ic(1, 2);
    const double mx = mu(0), my = mu(1), mz = mu(2);
    // heights h = N·p + d = N·(p - s) + h(s); the outliers' moments are subtracted from
    // the region's (outliers are few), which gives the inliers' moments.
    const double nx = N_pi(0), ny = N_pi(1), nz = N_pi(2);
    const double hs = nx * sx + ny * sy + nz * sz + d;
    inlier.resize(static_cast<std::size_t>(m));
    std::uint8_t* inl = inlier.data();
    Moments outl;
    double hmax = -std::numeric_limits<double>::infinity();
    std::int64_t j = 0;
#if CAMPROJ_CLOUD_SSE2
    {  // two points per step, branch-free: outliers' moments through masked values
      const __m128d vsx = _mm_set1_pd(sx), vsy = _mm_set1_pd(sy), vsz = _mm_set1_pd(sz);
      const __m128d vmx = _mm_set1_pd(mx), vmy = _mm_set1_pd(my), vmz = _mm_set1_pd(mz);
      const __m128d c00 = _mm_set1_pd(i00), c11 = _mm_set1_pd(i11), c22 = _mm_set1_pd(i22),
                    c01 = _mm_set1_pd(i01), c02 = _mm_set1_pd(i02), c12 = _mm_set1_pd(i12);
      const __m128d vT2 = _mm_set1_pd(T2), vnx = _mm_set1_pd(nx), vny = _mm_set1_pd(ny),
                    vnz = _mm_set1_pd(nz),
                    ninf = _mm_set1_pd(-std::numeric_limits<double>::infinity());
      __m128d o1x = _mm_setzero_pd(), o1y = o1x, o1z = o1x, oxx = o1x, oxy = o1x, oxz = o1x,
              oyy = o1x, oyz = o1x, ozz = o1x, vh = ninf;
      std::int64_t n_out = 0;
      for (; j + 2 <= m; j += 2) {
        const float* p = p0 + 3 * j;
        const __m128d x = _mm_sub_pd(_mm_set_pd(p[3], p[0]), vsx);
        const __m128d y = _mm_sub_pd(_mm_set_pd(p[4], p[1]), vsy);
        const __m128d z = _mm_sub_pd(_mm_set_pd(p[5], p[2]), vsz);
        const __m128d cx = _mm_sub_pd(x, vmx), cy = _mm_sub_pd(y, vmy), cz = _mm_sub_pd(z, vmz);
        // d2 = i00 cx cx + i11 cy cy + i22 cz cz + i01 cx cy + i02 cx cz + i12 cy cz, in
        // the scalar tail's order
        __m128d d2 = _mm_mul_pd(_mm_mul_pd(c00, cx), cx);
        d2 = _mm_add_pd(d2, _mm_mul_pd(_mm_mul_pd(c11, cy), cy));
        d2 = _mm_add_pd(d2, _mm_mul_pd(_mm_mul_pd(c22, cz), cz));
        d2 = _mm_add_pd(d2, _mm_mul_pd(_mm_mul_pd(c01, cx), cy));
        d2 = _mm_add_pd(d2, _mm_mul_pd(_mm_mul_pd(c02, cx), cz));
        d2 = _mm_add_pd(d2, _mm_mul_pd(_mm_mul_pd(c12, cy), cz));
        const __m128d keep = _mm_cmplt_pd(d2, vT2);
        const int bits = _mm_movemask_pd(keep);
        inl[j] = static_cast<std::uint8_t>(bits & 1);
        inl[j + 1] = static_cast<std::uint8_t>(bits >> 1);
        const __m128d hj =
            _mm_add_pd(_mm_add_pd(_mm_mul_pd(vnx, x), _mm_mul_pd(vny, y)), _mm_mul_pd(vnz, z));
        vh = _mm_max_pd(vh, _mm_or_pd(_mm_and_pd(keep, hj), _mm_andnot_pd(keep, ninf)));
        if (bits != 3) {  // rare: some outlier in the pair
          const __m128d xo = _mm_andnot_pd(keep, x), yo = _mm_andnot_pd(keep, y),
                        zo = _mm_andnot_pd(keep, z);
          o1x = _mm_add_pd(o1x, xo);
          o1y = _mm_add_pd(o1y, yo);
          o1z = _mm_add_pd(o1z, zo);
          oxx = _mm_add_pd(oxx, _mm_mul_pd(xo, xo));
          oxy = _mm_add_pd(oxy, _mm_mul_pd(xo, yo));
          oxz = _mm_add_pd(oxz, _mm_mul_pd(xo, zo));
          oyy = _mm_add_pd(oyy, _mm_mul_pd(yo, yo));
          oyz = _mm_add_pd(oyz, _mm_mul_pd(yo, zo));
          ozz = _mm_add_pd(ozz, _mm_mul_pd(zo, zo));
          n_out += 2 - (bits & 1) - (bits >> 1);
        }
      }
      auto hsum = [](__m128d v) {
        alignas(16) double t[2];
        _mm_store_pd(t, v);
        return t[0] + t[1];
      };
      outl.s1[0] = hsum(o1x);
      outl.s1[1] = hsum(o1y);
      outl.s1[2] = hsum(o1z);
      outl.s2[0] = hsum(oxx);
      outl.s2[1] = hsum(oxy);
      outl.s2[2] = hsum(oxz);
      outl.s2[3] = hsum(oyy);
      outl.s2[4] = hsum(oyz);
      outl.s2[5] = hsum(ozz);
      outl.m = n_out;
      alignas(16) double t[2];
      _mm_store_pd(t, vh);
      hmax = std::max(t[0], t[1]);
    }
#endif
    for (; j < m; ++j) {
      const float* p = p0 + 3 * j;
      const double x = p[0] - sx, y = p[1] - sy, z = p[2] - sz;
      const double cx = x - mx, cy = y - my, cz = z - mz;
      const double d2 = i00 * cx * cx + i11 * cy * cy + i22 * cz * cz + i01 * cx * cy +
                        i02 * cx * cz + i12 * cy * cz;
      const bool keep = d2 < T2;
      inl[j] = static_cast<std::uint8_t>(keep);
      const double hj = nx * x + ny * y + nz * z;
      hmax = keep && hj > hmax ? hj : hmax;
      if (!keep) outl.add(x, y, z);
    }
    Moments in = all;
    in.subtract(outl);
    out.inliers(r) = in.m;
    if (in.m < params.min_points) continue;
    hmax += hs;

    // PCA of the inliers.
    const Eigen::Vector3d mean = in.mean_offset() + Eigen::Vector3d(sx, sy, sz);
    const Eigen::Matrix3d cov_in = in.covariance();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov_in);
    const Eigen::Matrix3d V = es.eigenvectors();  // columns, eigenvalues ascending
    const Eigen::Vector3d lam = es.eigenvalues();
    // x3: the most aligned with N_π (the seed says "smallest inner product"; only the most
    // aligned one gives the up axis its x_π1, x_π2 construction needs).
    int i3 = 0;
    double best = -1.0;
    for (int c = 0; c < 3; ++c) {
      const double a = std::fabs(V.col(c).dot(N_pi));
      if (a > best) {
        best = a;
        i3 = c;
      }
    }
    const int ia = i3 == 0 ? 1 : 0, ib = i3 == 2 ? 1 : 2;  // the other two, ascending
    const int i1 = ib, i2 = ia;                            // x1: the larger eigenvalue
    Eigen::Vector3d x3 = V.col(i3), x1 = V.col(i1);
    if (x3.dot(N_pi) < 0.0) x3 = -x3;
    if (x1.dot(mean) > 0.0) x1 = -x1;  // x1 · (-mean) >= 0: toward the camera side
    const Eigen::Vector3d x2 = x3.cross(x1);

    // Extents over the inliers (a range does not depend on the shift s).
    const double inf = std::numeric_limits<double>::infinity();
    const double a0 = x1(0), a1 = x1(1), a2 = x1(2), b0 = x2(0), b1 = x2(1), b2 = x2(2);
    double lo1 = inf, hi1 = -inf, lo2 = inf, hi2 = -inf;
    j = 0;
#if CAMPROJ_CLOUD_SSE2
    {
      const __m128d vsx = _mm_set1_pd(sx), vsy = _mm_set1_pd(sy), vsz = _mm_set1_pd(sz);
      const __m128d va0 = _mm_set1_pd(a0), va1 = _mm_set1_pd(a1), va2 = _mm_set1_pd(a2),
                    vb0 = _mm_set1_pd(b0), vb1 = _mm_set1_pd(b1), vb2 = _mm_set1_pd(b2);
      const __m128d pinf = _mm_set1_pd(inf), ninf = _mm_set1_pd(-inf);
      __m128d l1 = pinf, h1 = ninf, l2 = pinf, h2 = ninf;
      for (; j + 2 <= m; j += 2) {
        const float* p = p0 + 3 * j;
        const __m128d x = _mm_sub_pd(_mm_set_pd(p[3], p[0]), vsx);
        const __m128d y = _mm_sub_pd(_mm_set_pd(p[4], p[1]), vsy);
        const __m128d z = _mm_sub_pd(_mm_set_pd(p[5], p[2]), vsz);
        const __m128d e1 =
            _mm_add_pd(_mm_add_pd(_mm_mul_pd(va0, x), _mm_mul_pd(va1, y)), _mm_mul_pd(va2, z));
        const __m128d e2 =
            _mm_add_pd(_mm_add_pd(_mm_mul_pd(vb0, x), _mm_mul_pd(vb1, y)), _mm_mul_pd(vb2, z));
        const __m128d k = _mm_castsi128_pd(_mm_set_epi64x(-static_cast<std::int64_t>(inl[j + 1]),
                                                          -static_cast<std::int64_t>(inl[j])));
        l1 = _mm_min_pd(l1, _mm_or_pd(_mm_and_pd(k, e1), _mm_andnot_pd(k, pinf)));
        h1 = _mm_max_pd(h1, _mm_or_pd(_mm_and_pd(k, e1), _mm_andnot_pd(k, ninf)));
        l2 = _mm_min_pd(l2, _mm_or_pd(_mm_and_pd(k, e2), _mm_andnot_pd(k, pinf)));
        h2 = _mm_max_pd(h2, _mm_or_pd(_mm_and_pd(k, e2), _mm_andnot_pd(k, ninf)));
      }
      alignas(16) double t[2];
      _mm_store_pd(t, l1);
      lo1 = std::min(t[0], t[1]);
      _mm_store_pd(t, h1);
      hi1 = std::max(t[0], t[1]);
      _mm_store_pd(t, l2);
      lo2 = std::min(t[0], t[1]);
      _mm_store_pd(t, h2);
      hi2 = std::max(t[0], t[1]);
    }
#endif
    for (; j < m; ++j) {
      const float* p = p0 + 3 * j;
      const double x = p[0] - sx, y = p[1] - sy, z = p[2] - sz;
      const double e1 = a0 * x + a1 * y + a2 * z, e2 = b0 * x + b1 * y + b2 * z;
      const bool k = inl[j] != 0;
      lo1 = k && e1 < lo1 ? e1 : lo1;
      hi1 = k && e1 > hi1 ? e1 : hi1;
      lo2 = k && e2 < lo2 ? e2 : lo2;
      hi2 = k && e2 > hi2 ? e2 : hi2;
    }

    // Table-plane quantities (seed §3.4, Eq. (2)).
    const Eigen::Vector3d p_pi = mean - (N_pi.dot(mean) + d) * N_pi;
    Eigen::Vector3d xp1 = N_pi.cross(x1.cross(N_pi)).normalized();
    Eigen::Vector3d xp2 = N_pi.cross(x2.cross(N_pi)).normalized();
    if (xp1.dot(p_pi) > 0.0) xp1 = -xp1;  // x_πi · (-p_π) >= 0
    if (xp2.dot(p_pi) > 0.0) xp2 = -xp2;
    Eigen::Vector3d c = -p_pi + N_pi.dot(p_pi) * N_pi;
    const double cn = c.norm();
    c = cn > 0.0 ? Eigen::Vector3d(c / cn) : Eigen::Vector3d::Zero();
    const Eigen::Vector3d w = xp1.dot(c) >= xp2.dot(c) ? xp1 : xp2;
    const Eigen::Vector3d wp = N_pi.cross(w);

    Eigen::Matrix3d axes;
    axes.col(0) = x1;
    axes.col(1) = x2;
    axes.col(2) = x3;
    write_row(out.mean, r, mean);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) out.axes(r, 3 * i + j) = axes(i, j);
    }
    out.eigenvalues(r, 0) = lam(i1);
    out.eigenvalues(r, 1) = lam(i2);
    out.eigenvalues(r, 2) = lam(i3);
    write_row(out.p_pi, r, p_pi);
    write_row(out.x_pi1, r, xp1);
    write_row(out.x_pi2, r, xp2);
    write_row(out.w, r, w);
    write_row(out.w_prime, r, wp);
    out.extent_m(r, 0) = hi1 - lo1;
    out.extent_m(r, 1) = hi2 - lo2;
    out.extent_m(r, 2) = hmax;
    out.valid(r) = true;
  }
}

}  // namespace camproj::cloud
