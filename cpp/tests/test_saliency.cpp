// camproj::saliency without Python: properties of the Itti-Koch-Niebur model with seed
// §3.3's disparity feature and seed §2.2's weights, W(M) = -log p(M).
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "camproj/saliency.hpp"

namespace sal = camproj::saliency;

namespace {

struct Result {
  camproj::RowMajorF s, c;
  std::array<float, sal::kFeatures> w;
};

Result run(const camproj::RowMajorU8& rgb, const camproj::RowMajorF& disp, double tau = 0.5) {
  const int H = static_cast<int>(disp.rows()), W = static_cast<int>(disp.cols());
  Result r;
  r.s.resize(H / 4, W / 4);
  r.c.resize(sal::kFeatures * (H / 4), W / 4);
  sal::saliency(sal::ConstU8Map(rgb.data(), H, 3 * W), sal::ConstFMap(disp.data(), H, W), tau,
                sal::FMap(r.s.data(), H / 4, W / 4),
                sal::FMap(r.c.data(), sal::kFeatures * (H / 4), W / 4), r.w);
  return r;
}

camproj::RowMajorU8 grey(int H, int W, std::uint8_t value) {
  return camproj::RowMajorU8::Constant(H, 3 * W, value);
}

}  // namespace

TEST(Saliency, UniformImageHasNothingSalient) {
  const int H = 120, W = 160;
  const Result r = run(grey(H, W, 128), camproj::RowMajorF::Zero(H, W));
  EXPECT_EQ(r.s.cwiseAbs().maxCoeff(), 0.f);
  EXPECT_EQ(r.c.cwiseAbs().maxCoeff(), 0.f);
  for (float w : r.w) EXPECT_EQ(w, 0.f);
}

TEST(Saliency, ARedSquareOnGreyIsTheMostSalientPlace) {
  const int H = 240, W = 320;
  camproj::RowMajorU8 rgb = grey(H, W, 110);
  const int u0 = 200, v0 = 60, side = 32;
  for (int v = v0; v < v0 + side; ++v) {
    for (int u = u0; u < u0 + side; ++u) {
      rgb(v, 3 * u) = 220;
      rgb(v, 3 * u + 1) = 30;
      rgb(v, 3 * u + 2) = 30;
    }
  }
  const Result r = run(rgb, camproj::RowMajorF::Zero(H, W));
  Eigen::Index y, x;
  const float mx = r.s.maxCoeff(&y, &x);
  EXPECT_FLOAT_EQ(mx, 1.f);  // S is divided by its maximum
  // the peak lies on the square (level 2: pixel / 4), within a level-2 pixel or two
  EXPECT_GE(x, u0 / 4 - 2);
  EXPECT_LT(x, (u0 + side) / 4 + 2);
  EXPECT_GE(y, v0 / 4 - 2);
  EXPECT_LT(y, (v0 + side) / 4 + 2);
  // no disparity, no disparity conspicuity: its weight is 0
  EXPECT_EQ(r.w[3], 0.f);
  EXPECT_GT(r.w[1], 0.f);  // colour counts
}

TEST(Saliency, DisparityAloneMakesAnObjectSalient) {
  const int H = 128, W = 128;
  camproj::RowMajorF disp = camproj::RowMajorF::Zero(H, W);
  disp.block(30, 70, 24, 24).setConstant(1.2f);  // a near object, 1 / 0.83 m
  const Result r = run(grey(H, W, 90), disp);
  Eigen::Index y, x;
  r.s.maxCoeff(&y, &x);
  EXPECT_GE(x, 70 / 4 - 2);
  EXPECT_LT(x, 94 / 4 + 2);
  EXPECT_GE(y, 30 / 4 - 2);
  EXPECT_LT(y, 54 / 4 + 2);
  EXPECT_GT(r.w[3], 0.f);
}

TEST(Saliency, NormalizeKeepsOnePeakAndSuppressesTwoEqualOnes) {
  // N(M) = M / m * (1 - mbar)^2, mbar = mean v / m over the local maxima but the global one
  camproj::RowMajorF one = camproj::RowMajorF::Zero(20, 20), out(20, 20);
  one(5, 5) = 4.f;
  one(15, 12) = 1.f;  // a second maximum at 1/4 of the first: mbar = 0.25
  sal::normalize_map(sal::ConstFMap(one.data(), 20, 20), 0.f, sal::FMap(out.data(), 20, 20));
  EXPECT_FLOAT_EQ(out(5, 5), 0.5625f);  // (1 - 0.25)^2
  EXPECT_FLOAT_EQ(out(15, 12), 0.140625f);
  camproj::RowMajorF two = camproj::RowMajorF::Zero(20, 20);
  two(5, 5) = 3.f;
  two(15, 12) = 3.f;  // mbar = 1: both suppressed
  sal::normalize_map(sal::ConstFMap(two.data(), 20, 20), 0.f, sal::FMap(out.data(), 20, 20));
  EXPECT_EQ(out.cwiseAbs().maxCoeff(), 0.f);
}

TEST(Saliency, FeatureWeightIsMinusLogOfTheMassAboveTau) {
  camproj::RowMajorF m = camproj::RowMajorF::Constant(1, 10, 0.1f);
  m(0, 3) = 1.f;  // p = 1 / (1 + 9 * 0.1) above tau max = 0.5
  const double p = 1.0 / (1.0 + 9.0 * static_cast<double>(0.1f));
  EXPECT_NEAR(sal::feature_weight(sal::ConstFMap(m.data(), 1, 10), 0.5), -std::log(p), 1e-6);
  const camproj::RowMajorF flat = camproj::RowMajorF::Constant(4, 4, 0.3f);
  EXPECT_EQ(sal::feature_weight(sal::ConstFMap(flat.data(), 4, 4), 0.5), 0.f);  // p = 1
  EXPECT_THROW(sal::feature_weight(sal::ConstFMap(flat.data(), 4, 4), 1.0), std::invalid_argument);
}

TEST(Saliency, BadSizesThrow) {
  const camproj::RowMajorU8 rgb = grey(66, 64, 0);  // 66 is not a multiple of 4
  camproj::RowMajorF disp = camproj::RowMajorF::Zero(66, 64), s(16, 16), c(64, 16);
  std::array<float, sal::kFeatures> w{};
  EXPECT_THROW(
      sal::saliency(sal::ConstU8Map(rgb.data(), 66, 192), sal::ConstFMap(disp.data(), 66, 64), 0.5,
                    sal::FMap(s.data(), 16, 16), sal::FMap(c.data(), 64, 16), w),
      std::invalid_argument);
}
