// camproj::plane without Python: the support plane of a depth map (seed §3.2's π found from
// depth alone) recovered from the analytic scene, boxes and noise included.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "camproj/plane.hpp"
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
