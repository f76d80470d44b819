// Support plane from depth alone (camproj/plane.hpp): RANSAC, then the seed's §3.2 SVD.
#include "camproj/plane.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "plane_rows.hpp"
#include "simd.hpp"

namespace camproj::plane {

std::uint64_t splitmix64_next(std::uint64_t& state) {
  state += 0x9E3779B97F4A7C15ULL;
  std::uint64_t z = state;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

namespace {

// finite and > 0 (NaN fails both comparisons)
bool valid_depth(float z) { return z > 0.0f && z < std::numeric_limits<float>::infinity(); }

// Caps that keep a call finite in time whatever its arguments (a fuzzer's 2^31 - 1 runs
// for hours): far above what a fit needs (100 and 2 by default).
constexpr int kMaxIterations = 100000;
constexpr int kMaxRefineIterations = 100;

void check(const Eigen::Matrix3d& K, const PlaneFitParams& p) {
  if (!K.allFinite()) throw std::invalid_argument("K: must be finite");
  if (K(0, 1) != 0 || K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1) {
    throw std::invalid_argument("K: must be a pinhole matrix [[fx,0,cx],[0,fy,cy],[0,0,1]]");
  }
  if (!(K(0, 0) > 0 && K(1, 1) > 0)) throw std::invalid_argument("K: fx and fy must be > 0");
  if (p.stride_px < 1) throw std::invalid_argument("stride_px: must be >= 1");
  if (p.iterations < 1 || p.iterations > kMaxIterations) {
    throw std::invalid_argument("iterations: must be in [1, " + std::to_string(kMaxIterations) +
                                "]");
  }
  if (!(p.inlier_m > 0 && std::isfinite(p.inlier_m))) {
    throw std::invalid_argument("inlier_m: must be > 0 and finite");
  }
  if (p.refine_iterations < 0 || p.refine_iterations > kMaxRefineIterations) {
    throw std::invalid_argument("refine_iterations: must be in [0, " +
                                std::to_string(kMaxRefineIterations) + "]");
  }
  if (!(p.confidence > 0 && p.confidence <= 1)) {
    throw std::invalid_argument("confidence: must be in (0, 1]");
  }
}

}  // namespace

namespace detail {

void moments_row_plain(const float* z, const double* a, const double* na, int n, const RowArgs& r,
                       Lanes& acc) {
  for (int u0 = 0; u0 < n; u0 += kLanes) {
    for (int l = 0; l < kLanes; ++l) {
      const int u = u0 + l;
      const float zf = z[u];
      if (!valid_depth(zf)) continue;
      const double zz = zf;
      if (!(std::abs(zz * (na[u] + r.nb) + r.d) < r.inlier_m)) continue;
      const double dx = zz * a[u] - r.c0x, dy = zz * r.bv - r.c0y, dz = zz - r.c0z;
      acc[0][l] += dx;
      acc[1][l] += dy;
      acc[2][l] += dz;
      acc[3][l] += dx * dx;
      acc[4][l] += dx * dy;
      acc[5][l] += dx * dz;
      acc[6][l] += dy * dy;
      acc[7][l] += dy * dz;
      acc[8][l] += dz * dz;
      acc[9][l] += 1.0;
    }
  }
}

#if CAMPROJ_AVX2
CAMPROJ_AVX2_TARGET void moments_row_avx2(const float* z, const double* a, const double* na, int n,
                                          const RowArgs& r, Lanes& acc) {
  __m256d t[kMoments];
  for (int q = 0; q < kMoments; ++q) t[q] = _mm256_loadu_pd(acc[q]);
  const __m256d nb = _mm256_set1_pd(r.nb), d = _mm256_set1_pd(r.d);
  const __m256d lim = _mm256_set1_pd(r.inlier_m), bv = _mm256_set1_pd(r.bv);
  const __m256d c0x = _mm256_set1_pd(r.c0x), c0y = _mm256_set1_pd(r.c0y);
  const __m256d c0z = _mm256_set1_pd(r.c0z), sign = _mm256_set1_pd(-0.0);
  const __m256d one = _mm256_set1_pd(1.0);
  const __m128i zero = _mm_setzero_si128(), inf_bits = _mm_set1_epi32(0x7f800000);
  for (int u0 = 0; u0 < n; u0 += kLanes) {
    const __m128 zf = _mm_loadu_ps(z + u0);
    // finite and > 0, on the bits: 0 < bits < +inf's (negatives, -0 and NaNs fall outside)
    const __m128i zi = _mm_castps_si128(zf);
    const __m128i ok = _mm_and_si128(_mm_cmpgt_epi32(zi, zero), _mm_cmplt_epi32(zi, inf_bits));
    const __m256d ok4 = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(ok));
    const __m256d zz = _mm256_cvtps_pd(zf);  // NaN or inf in a lane that ok4 drops
    const __m256d h =
        _mm256_add_pd(_mm256_mul_pd(zz, _mm256_add_pd(_mm256_loadu_pd(na + u0), nb)), d);
    const __m256d in =
        _mm256_and_pd(ok4, _mm256_cmp_pd(_mm256_andnot_pd(sign, h), lim, _CMP_LT_OQ));
    const __m256d dx =
        _mm256_and_pd(in, _mm256_sub_pd(_mm256_mul_pd(zz, _mm256_loadu_pd(a + u0)), c0x));
    const __m256d dy = _mm256_and_pd(in, _mm256_sub_pd(_mm256_mul_pd(zz, bv), c0y));
    const __m256d dz = _mm256_and_pd(in, _mm256_sub_pd(zz, c0z));
    t[0] = _mm256_add_pd(t[0], dx);
    t[1] = _mm256_add_pd(t[1], dy);
    t[2] = _mm256_add_pd(t[2], dz);
    t[3] = _mm256_add_pd(t[3], _mm256_mul_pd(dx, dx));
    t[4] = _mm256_add_pd(t[4], _mm256_mul_pd(dx, dy));
    t[5] = _mm256_add_pd(t[5], _mm256_mul_pd(dx, dz));
    t[6] = _mm256_add_pd(t[6], _mm256_mul_pd(dy, dy));
    t[7] = _mm256_add_pd(t[7], _mm256_mul_pd(dy, dz));
    t[8] = _mm256_add_pd(t[8], _mm256_mul_pd(dz, dz));
    t[9] = _mm256_add_pd(t[9], _mm256_and_pd(in, one));
  }
  for (int q = 0; q < kMoments; ++q) _mm256_storeu_pd(acc[q], t[q]);
}
#endif

MomentsRow moments_row() {
  static const MomentsRow chosen = [] {
    const char* isa = std::getenv("CAMPROJ_PLANE_ISA");
    const bool baseline = isa != nullptr && std::string(isa) == "baseline";
#if CAMPROJ_AVX2
    if (!baseline && __builtin_cpu_supports("avx2")) return &moments_row_avx2;
#else
    (void)baseline;
#endif
    return &moments_row_plain;
  }();
  return chosen;
}

}  // namespace detail

int adaptive_iterations(double inlier_fraction, double confidence, int cap) {
  const double w3 = inlier_fraction * inlier_fraction * inlier_fraction;
  if (!(confidence < 1.0) || !(w3 > 0.0)) return cap;
  if (!(w3 < 1.0)) return 1;
  const double n = std::ceil(std::log(1.0 - confidence) / std::log(1.0 - w3));
  return n < static_cast<double>(cap) ? std::max(static_cast<int>(n), 1) : cap;
}

PlaneFit fit_support_plane(const ConstFMap& depth, const Eigen::Matrix3d& K,
                           const PlaneFitParams& p) {
  check(K, p);
  const Eigen::Index H = depth.rows(), W = depth.cols();
  const double fx = K(0, 0), fy = K(1, 1), cx = K(0, 2), cy = K(1, 2);
  std::vector<double> a(static_cast<std::size_t>(W)), b(static_cast<std::size_t>(H));
  for (Eigen::Index u = 0; u < W; ++u) a[u] = (static_cast<double>(u) - cx) / fx;
  for (Eigen::Index v = 0; v < H; ++v) b[v] = (static_cast<double>(v) - cy) / fy;

  // 1. the sample cloud, one array per coordinate
  std::vector<double> xs, ys, zs;
  for (Eigen::Index v = 0; v < H; v += p.stride_px) {
    for (Eigen::Index u = 0; u < W; u += p.stride_px) {
      const float zf = depth(v, u);
      if (!valid_depth(zf)) continue;
      const double z = zf;
      xs.push_back(z * a[u]);
      ys.push_back(z * b[v]);
      zs.push_back(z);
    }
  }
  PlaneFit fit;
  const std::size_t n_s = zs.size();
  if (n_s < 3) return fit;

  // 2. RANSAC
  std::uint64_t state = p.seed;
  Eigen::Vector4d best = Eigen::Vector4d::Zero();
  std::int64_t best_count = -1;
  int needed = p.iterations;
  for (int it = 0; it < std::min(p.iterations, needed); ++it) {
    const std::size_t i0 = splitmix64_next(state) % n_s;
    const std::size_t i1 = splitmix64_next(state) % n_s;
    const std::size_t i2 = splitmix64_next(state) % n_s;
    if (i0 == i1 || i0 == i2 || i1 == i2) continue;
    const double e1x = xs[i1] - xs[i0], e1y = ys[i1] - ys[i0], e1z = zs[i1] - zs[i0];
    const double e2x = xs[i2] - xs[i0], e2y = ys[i2] - ys[i0], e2z = zs[i2] - zs[i0];
    double nx = e1y * e2z - e1z * e2y;
    double ny = e1z * e2x - e1x * e2z;
    double nz = e1x * e2y - e1y * e2x;
    const double norm = std::sqrt(nx * nx + ny * ny + nz * nz);
    if (norm < 1e-12) continue;
    nx /= norm;
    ny /= norm;
    nz /= norm;
    double d = -(nx * xs[i0] + ny * ys[i0] + nz * zs[i0]);
    if (d < 0) {
      nx = -nx;
      ny = -ny;
      nz = -nz;
      d = -d;
    }
    if (!(ny <= p.max_normal_y)) continue;
    std::int64_t count = 0;
    for (std::size_t k = 0; k < n_s; ++k) {
      count += std::abs(nx * xs[k] + ny * ys[k] + nz * zs[k] + d) < p.inlier_m;
    }
    if (count > best_count) {
      best_count = count;
      best << nx, ny, nz, d;
      needed = adaptive_iterations(static_cast<double>(count) / static_cast<double>(n_s),
                                   p.confidence, p.iterations);
    }
  }
  if (best_count < 0) return fit;
  fit.found = true;
  fit.plane = best;
  fit.hypothesis_inliers = best_count;

  // 3. refinement on the full image
  // per pass: the pass's columns (every step-th) packed and padded with holes (z = 0) to a
  // multiple of kLanes, so that the row kernel runs whole blocks; a full-resolution row
  // is read in place when W is such a multiple
  using detail::kLanes;
  using detail::kMoments;
  const detail::MomentsRow moments_row = detail::moments_row();
  const std::size_t wp = static_cast<std::size_t>((W + kLanes - 1) / kLanes * kLanes);
  std::vector<double> as(wp, 0.0), nas(wp, 0.0);
  std::vector<float> zrow(wp, 0.0f);
  for (int r = 0; r < p.refine_iterations; ++r) {
    const Eigen::Vector3d n = fit.plane.head<3>();
    const double d = fit.plane[3];
    const Eigen::Vector3d c0 = -d * n;
    // every pass but the last on every 2nd row and column: the last one decides
    const Eigen::Index step = r + 1 < p.refine_iterations ? 2 : 1;
    const Eigen::Index nu = (W + step - 1) / step;
    const int n_cols = static_cast<int>((nu + kLanes - 1) / kLanes * kLanes);
    const bool in_place = step == 1 && n_cols == W;
    for (Eigen::Index j = 0; j < nu; ++j) {
      as[j] = a[j * step];
      nas[j] = n[0] * as[j];
    }
    detail::Lanes lanes = {};
    for (Eigen::Index v = 0; v < H; v += step) {
      const float* row = depth.data() + v * W;
      if (!in_place) {
        for (Eigen::Index j = 0; j < nu; ++j) zrow[j] = row[j * step];
        for (Eigen::Index j = nu; j < n_cols; ++j) zrow[j] = 0.0f;
      }
      const double bv = b[v];
      const detail::RowArgs args{bv, n[1] * bv + n[2], d, p.inlier_m, c0[0], c0[1], c0[2]};
      moments_row(in_place ? row : zrow.data(), as.data(), nas.data(), n_cols, args, lanes);
    }
    // the lanes added in lane order (the same bits whichever row kernel ran)
    double sums[kMoments] = {};
    for (int q = 0; q < kMoments; ++q) {
      for (int l = 0; l < kLanes; ++l) sums[q] += lanes[q][l];
    }
    const std::int64_t k = static_cast<std::int64_t>(sums[9]);
    const double* s = sums;
    const double* ss = sums + 3;
    if (k < 3) break;
    const double inv = 1.0 / static_cast<double>(k);
    const Eigen::Vector3d mean_d(s[0] * inv, s[1] * inv, s[2] * inv);
    Eigen::Matrix3d C;
    C << ss[0] * inv, ss[1] * inv, ss[2] * inv, ss[1] * inv, ss[3] * inv, ss[4] * inv, ss[2] * inv,
        ss[4] * inv, ss[5] * inv;
    C -= mean_d * mean_d.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
    Eigen::Vector3d nn = eig.eigenvectors().col(0);
    const Eigen::Vector3d m = c0 + mean_d;
    double dd = -nn.dot(m);
    if (dd < 0) {
      nn = -nn;
      dd = -dd;
    }
    fit.plane << nn, dd;
    fit.inliers = k;
    fit.rms_m = std::sqrt(std::max(eig.eigenvalues()[0], 0.0));
  }
  return fit;
}

namespace {

/// One row of the flying-pixel filter over the zero-padded readings: up, mid, dn are the
/// padded rows (W + 2 floats, mid[x + 1] the pixel x), out the row's W outputs; tol,
/// support, against: W-long scratch rows. Neighbour by neighbour over the whole row, so
/// that every loop vectorises (comparisons and one subtraction each: the same bits).
CAMPROJ_CLONES void flying_row(const float* up, const float* mid, const float* dn, int W,
                               float abs_m, float rel, int min_support, float* tol,
                               std::int32_t* support, std::int32_t* against, float* out) {
  const float* c = mid + 1;
  for (int x = 0; x < W; ++x) {
    tol[x] = std::max(abs_m, rel * c[x]);
    support[x] = 0;
    against[x] = 0;
  }
  const float* nbs[8] = {up, up + 1, up + 2, mid, mid + 2, dn, dn + 1, dn + 2};
  for (const float* nb : nbs) {
    for (int x = 0; x < W; ++x) {
      const std::int32_t on = nb[x] > 0.0f;
      const std::int32_t agree = std::fabs(nb[x] - c[x]) <= tol[x];
      support[x] += on & agree;
      against[x] |= on & (agree ^ 1);
    }
  }
  for (int x = 0; x < W; ++x) {
    const bool keep = c[x] > 0.0f && (support[x] >= min_support || against[x] == 0);
    out[x] = keep ? c[x] : 0.0f;
  }
}

}  // namespace

void remove_flying_pixels(const ConstFMap& depth_m, float support_abs_m, float support_rel,
                          int min_support, FMap out) {
  const Eigen::Index H = depth_m.rows(), W = depth_m.cols();
  if (out.rows() != H || out.cols() != W) {
    throw std::invalid_argument("out: must have depth_m's shape");
  }
  if (!(std::isfinite(support_abs_m) && support_abs_m >= 0.0f)) {
    throw std::invalid_argument("support_abs_m: must be finite and >= 0");
  }
  if (!(std::isfinite(support_rel) && support_rel >= 0.0f)) {
    throw std::invalid_argument("support_rel: must be finite and >= 0");
  }
  if (min_support < 0 || min_support > 8)
    throw std::invalid_argument("min_support: must be in [0, 8]");
  if (H == 0 || W == 0) return;
  thread_local std::vector<float> pad, tol;
  thread_local std::vector<std::int32_t> support, against;
  const Eigen::Index P = W + 2;
  tol.resize(static_cast<std::size_t>(W));
  support.resize(static_cast<std::size_t>(W));
  against.resize(static_cast<std::size_t>(W));
  pad.assign(static_cast<std::size_t>((H + 2) * P), 0.0f);
  for (Eigen::Index y = 0; y < H; ++y) {
    const float* src = depth_m.data() + y * W;
    float* dst = pad.data() + (y + 1) * P + 1;
    for (Eigen::Index x = 0; x < W; ++x) {
      const float z = src[x];
      dst[x] = (std::isfinite(z) && z > 0.0f) ? z : 0.0f;
    }
  }
  for (Eigen::Index y = 0; y < H; ++y) {
    const float* up = pad.data() + y * P;
    flying_row(up, up + P, up + 2 * P, static_cast<int>(W), support_abs_m, support_rel, min_support,
               tol.data(), support.data(), against.data(), out.data() + y * W);
  }
}

}  // namespace camproj::plane
