// Point-cloud kernels, step 1: preprocess_disparity (disparity map, table rule Mᵢᵀπ ≤ 0,
// background removal by the histogram maximum and the workspace box). Seed §3.2, §3.3;
// the math is documented step by step in camproj/cloud.hpp.
#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "cloud/internal.hpp"
#include "simd.hpp"

namespace camproj::cloud {

namespace {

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
#if CAMPROJ_SSE2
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
#if CAMPROJ_SSE2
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
#if CAMPROJ_SSE2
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

}  // namespace camproj::cloud
