// Point-cloud kernels, step 4: object_frames (Mahalanobis outlier removal with threshold
// T, PCA axes, p_π, x_πi = N_π × (x_i × N_π), Eq. (2) for w, w′ = N_π × w). Seed §3.4;
// the math is documented step by step in camproj/cloud.hpp.
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "cloud/internal.hpp"
#include "simd.hpp"

namespace camproj::cloud {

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
#if CAMPROJ_SSE2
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
#if CAMPROJ_SSE2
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
#if CAMPROJ_SSE2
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
