// camproj::light without Python: the projector as the dual of a pinhole camera (seed §2.1)
// throwing the bitmap it displays (seed §3.4) onto a wall, with its shadow test.
#include <gtest/gtest.h>

#include <cmath>

#include "camproj/light.hpp"

namespace light = camproj::light;

namespace {

constexpr int H = 96, W = 128;

struct Rig {
  Eigen::Matrix3d K;
  camproj::RowMajorF depth;  ///< a fronto-parallel wall at z_m
  camproj::RowMajorU8 room, albedo;
  Rig(float z_m) {
    K << 100.0, 0.0, 63.5, 0.0, 100.0, 47.5, 0.0, 0.0, 1.0;
    depth = camproj::RowMajorF::Constant(H, W, z_m);
    room = camproj::RowMajorU8::Zero(H, 3 * W);
    albedo = camproj::RowMajorU8::Constant(H, 3 * W, 255);
  }
};

/// Composites a projector at the camera's centre (T_p_c = I, same K, the shadow map = the
/// camera's depth) showing `bitmap` (grey, H x W).
void composite(const Rig& r, const camproj::RowMajorF& shadow, const camproj::RowMajorU8& bitmap,
               camproj::RowMajorU8& out, camproj::RowMajorF& irr) {
  out.resize(H, 3 * W);
  irr.resize(H, 3 * W);
  light::composite_projector(
      light::ConstU8Map(r.room.data(), H, 3 * W), light::ConstU8Map(r.albedo.data(), H, 3 * W),
      light::ConstFMap(r.depth.data(), H, W), r.K, Eigen::Matrix4d::Identity(),
      light::ConstFMap(shadow.data(), H, W), r.K, light::ConstU8Map(bitmap.data(), H, W), 1, r.K,
      light::CompositeParams{}, light::U8Map(out.data(), H, 3 * W),
      light::FMap(irr.data(), H, 3 * W));
}

}  // namespace

TEST(Light, TablesAreTheGammaCurves) {
  const auto lin = light::linear_lut();
  EXPECT_EQ(lin[0], 0.f);
  EXPECT_EQ(lin[255], 1.f);
  EXPECT_NEAR(lin[128], std::pow(128.0 / 255.0, 2.2), 1e-7);
  const auto enc = light::encode_lut();
  EXPECT_EQ(enc[0], 0);
  EXPECT_EQ(enc[light::kEncodeLutSize - 1], 255);
  const auto em = light::emission_lut(0.01);
  EXPECT_FLOAT_EQ(em[0], 0.01f);
  EXPECT_FLOAT_EQ(em[255], 1.f);
}

TEST(Light, WhiteBitmapLightsTheWallByTheInverseSquareAndCosine) {
  const Rig r(1.0f);
  const camproj::RowMajorU8 white = camproj::RowMajorU8::Constant(H, W, 255);
  camproj::RowMajorU8 out;
  camproj::RowMajorF irr;
  composite(r, r.depth, white, out, irr);
  const double g = light::CompositeParams{}.projector_irradiance;
  for (int v : {0, 20, 47, 90}) {
    for (int u : {0, 31, 64, 127}) {
      // X = z (a, b, 1), r = |X|, normal -z, cos = z / r: E = g cos / r^2 = g z / r^3
      const double a = (u - 63.5) / 100.0, b = (v - 47.5) / 100.0;
      const double rr = std::sqrt(a * a + b * b + 1.0);
      for (int ch = 0; ch < 3; ++ch) {
        EXPECT_NEAR(irr(v, 3 * u + ch), g / (rr * rr * rr), 1e-5) << u << ", " << v;
      }
    }
  }
  EXPECT_EQ(out(47, 3 * 64), 255);  // white albedo under E > 1 saturates
}

TEST(Light, ShadowedAndEmptyPixelsGetNoLight) {
  Rig r(2.0f);
  r.depth.block(0, 0, H, 10).setZero();  // no surface on the left
  // an occluder in the projector's view, 1 m in front of the wall, over columns 80..99
  camproj::RowMajorF shadow = r.depth;
  shadow.block(0, 80, H, 20).setConstant(1.0f);
  const camproj::RowMajorU8 white = camproj::RowMajorU8::Constant(H, W, 255);
  camproj::RowMajorU8 out;
  camproj::RowMajorF irr;
  composite(r, shadow, white, out, irr);
  EXPECT_EQ(irr(40, 3 * 5), 0.f);    // no surface
  EXPECT_EQ(irr(40, 3 * 90), 0.f);   // in the shadow (3 x 3 PCF: all occluded)
  EXPECT_GT(irr(40, 3 * 60), 0.3f);  // lit: 1.6 / 4 at the centre
  EXPECT_EQ(out(40, 3 * 90), 0);     // room light 0
}

TEST(Light, BlackBitmapEmitsOnlyTheBlackLevel) {
  const Rig r(1.0f);
  const camproj::RowMajorU8 black = camproj::RowMajorU8::Zero(H, W);
  camproj::RowMajorU8 out;
  camproj::RowMajorF irr;
  composite(r, r.depth, black, out, irr);
  const light::CompositeParams p;
  // the centre pixel (63.5 is between columns 63 and 64): cos / r^2 ~ 1
  EXPECT_NEAR(irr(47, 3 * 63), p.projector_irradiance * p.black_level, 1e-4);
}
