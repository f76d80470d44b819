// camproj::plane without Python: the support plane of a depth map (seed §3.2's π found from
// depth alone) recovered from the analytic scene, boxes and noise included.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "camproj/plane.hpp"
#include "plane_rows.hpp"
#include "scene.hpp"

namespace plane = camproj::plane;
using camproj::testing::make_scene;
using camproj::testing::Rng;

TEST(Plane, Splitmix64MatchesTheReferenceSequence) {
  // Steele, Lea and Flood's splitmix64 from state 0: its first two outputs.
  std::uint64_t state = 0;
  EXPECT_EQ(plane::splitmix64_next(state), 0xE220A8397B1DCDAFULL);
  EXPECT_EQ(plane::splitmix64_next(state), 0x6E789E6AA1B965F4ULL);
}

TEST(Plane, AdaptiveIterations) {
  // ceil(log(1 - c) / log(1 - w^3)): w = 0.5, c = 0.99 -> ceil(34.49) = 35
  EXPECT_EQ(plane::adaptive_iterations(0.5, 0.99, 1000), 35);
  EXPECT_EQ(plane::adaptive_iterations(1.0, 0.99, 1000), 1);
  EXPECT_EQ(plane::adaptive_iterations(0.1, 0.999, 100), 100);  // capped
}

TEST(Plane, FitRecoversTheTableUnderBoxesAndNoise) {
  camproj::testing::Scene s =
      make_scene({{-0.1, 0.0, 0.15, 0.12, 0.10}, {0.15, 0.1, 0.1, 0.1, 0.2}});
  Rng rng(42);
  for (int i = 0; i < s.depth_m.size(); ++i) {
    float& z = s.depth_m.data()[i];
    z += static_cast<float>(rng.uniform(-0.002, 0.002));  // ±2 mm
    if (rng.uniform() < 0.02) z = 0.f;                    // holes
  }
  const plane::PlaneFit fit =
      plane::fit_support_plane(camproj::ConstFMap(s.depth_m.data(), s.H, s.W), s.K, {});
  ASSERT_TRUE(fit.found);
  const Eigen::Vector3d N = fit.plane.head<3>();
  EXPECT_NEAR(N.norm(), 1.0, 1e-9);
  EXPECT_GT(N.dot(s.plane.head<3>()), std::cos(0.2 * 3.141592653589793 / 180.0));  // < 0.2°
  EXPECT_NEAR(fit.plane(3), s.plane(3), 0.002);                                    // 2 mm
  EXPECT_LT(fit.rms_m, 0.0015);  // uniform ±2 mm noise: RMS 1.15 mm
  EXPECT_GT(fit.inliers, 200000);
}

TEST(Plane, NoSurfaceBelowTheCameraIsNotFound) {
  // a wall faced square-on (normal along -z) is not a support plane: ny > max_normal_y
  camproj::RowMajorF depth = camproj::RowMajorF::Constant(240, 320, 1.5f);
  Eigen::Matrix3d K;
  K << 300.0, 0.0, 159.5, 0.0, 300.0, 119.5, 0.0, 0.0, 1.0;
  const plane::PlaneFit fit =
      plane::fit_support_plane(camproj::ConstFMap(depth.data(), 240, 320), K, {});
  EXPECT_FALSE(fit.found);
}

TEST(Plane, NonReadingsCountAsHolesInTheRefinement) {
  // the refinement's lane sums test a reading on its bits: NaN, +-inf, negative and -0
  // readings must give the fit of the same map with zeros there, bit for bit
  camproj::testing::Scene s = make_scene({{-0.1, 0.0, 0.15, 0.12, 0.10}});
  Rng rng(7);
  camproj::RowMajorF odd = s.depth_m, zeros = s.depth_m;
  const float bad[5] = {NAN, INFINITY, -INFINITY, -0.5f, -0.0f};
  for (int i = 0; i < odd.size(); ++i) {
    if (rng.uniform() < 0.05) {
      odd.data()[i] = bad[i % 5];
      zeros.data()[i] = 0.f;
    }
  }
  const plane::PlaneFit a =
      plane::fit_support_plane(camproj::ConstFMap(odd.data(), s.H, s.W), s.K, {});
  const plane::PlaneFit b =
      plane::fit_support_plane(camproj::ConstFMap(zeros.data(), s.H, s.W), s.K, {});
  ASSERT_TRUE(a.found && b.found);
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_GT(a.inliers, 150000);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(a.plane[k], b.plane[k]);
  EXPECT_EQ(a.rms_m, b.rms_m);
}

#if CAMPROJ_AVX2
TEST(Plane, RowKernelsAgreeBitForBit) {
  // the refinement's AVX2 row kernel against the plain one, on rows of readings, holes and
  // non-readings, a band of them within inlier_m of the plane
  if (!__builtin_cpu_supports("avx2")) GTEST_SKIP() << "no AVX2 on this CPU";
  namespace detail = plane::detail;
  Rng rng(3);
  const int n = 640;
  std::vector<float> z(n);
  std::vector<double> a(n), na(n);
  const float bad[4] = {NAN, INFINITY, -1.0f, -0.0f};
  for (int trial = 0; trial < 50; ++trial) {
    const detail::RowArgs r{
        rng.uniform(-0.5, 0.5), rng.uniform(-1.0, -0.2), rng.uniform(0.3, 1.5), 0.01,
        rng.uniform(-0.1, 0.1), rng.uniform(-0.6, 0.6),  rng.uniform(-0.6, 0.6)};
    const double nx = rng.uniform(-0.1, 0.1);
    for (int u = 0; u < n; ++u) {
      a[u] = (u - 319.5) / 525.0;
      na[u] = nx * a[u];
      // on the plane z (na + nb) + d = 0, give or take 2 cm
      const double on = -r.d / (na[u] + r.nb);
      z[u] = static_cast<float>(on + rng.uniform(-0.02, 0.02));
      if (rng.uniform() < 0.1) z[u] = bad[u % 4];
      if (rng.uniform() < 0.1) z[u] = 0.0f;
    }
    detail::Lanes plain = {}, avx2 = {};
    for (int rep = 0; rep < 3; ++rep) {  // sums carried over rows, as over an image
      detail::moments_row_plain(z.data(), a.data(), na.data(), n, r, plain);
      detail::moments_row_avx2(z.data(), a.data(), na.data(), n, r, avx2);
    }
    for (int q = 0; q < detail::kMoments; ++q) {
      for (int l = 0; l < detail::kLanes; ++l) ASSERT_EQ(plain[q][l], avx2[q][l]) << q << " " << l;
    }
    EXPECT_GT(plain[9][0], 0.0);
  }
}
#endif
