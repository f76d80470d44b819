// camproj::dots without Python: the intensity centroid of a projected dot (the servo's
// re-centring, seed Sec. 4.3 / 5.3) on synthetic dots.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "camproj/dots.hpp"
#include "camproj/image.hpp"

namespace dots = camproj::dots;

namespace {

// A grey table (level 60) with a round Gaussian dot (peak 200 above it) at (cx, cy).
camproj::RowMajorU8 dot_image(double cx, double cy, double sigma) {
  camproj::RowMajorU8 img(120, 160);
  for (int v = 0; v < img.rows(); ++v) {
    for (int u = 0; u < img.cols(); ++u) {
      const double r2 = (u - cx) * (u - cx) + (v - cy) * (v - cy);
      img(v, u) = static_cast<std::uint8_t>(
          std::lround(60.0 + 190.0 * std::exp(-0.5 * r2 / (sigma * sigma))));
    }
  }
  return img;
}

}  // namespace

TEST(Dots, CentroidOfASymmetricDotIsItsCentre) {
  const camproj::RowMajorU8 img = dot_image(70.3, 50.6, 3.0);
  const camproj::ConstU8Map map(img.data(), img.rows(), img.cols());
  double cx = 0, cy = 0;
  ASSERT_TRUE(dots::dot_centroid(map, 72.0, 49.0, 9, 10.0, cx, cy));  // off by (1.7, -1.6)
  EXPECT_NEAR(cx, 70.3, 0.1);
  EXPECT_NEAR(cy, 50.6, 0.1);
}

TEST(Dots, NoDotWhereTheWindowLeavesTheImageOrThePeakIsLow) {
  const camproj::RowMajorU8 img = dot_image(70.0, 50.0, 3.0);
  const camproj::ConstU8Map map(img.data(), img.rows(), img.cols());
  double cx = -1, cy = -1;
  EXPECT_FALSE(dots::dot_centroid(map, 5.0, 50.0, 9, 0.0, cx, cy));     // x0 = -4
  EXPECT_FALSE(dots::dot_centroid(map, 70.0, 50.0, 9, 250.0, cx, cy));  // peak 190 above
  EXPECT_FALSE(dots::dot_centroid(map, NAN, 50.0, 9, 0.0, cx, cy));
  EXPECT_EQ(cx, -1);  // untouched
  // a flat window: the peak equals the border's median, every weight is 0
  const camproj::RowMajorU8 flat = camproj::RowMajorU8::Constant(40, 40, 90);
  EXPECT_FALSE(
      dots::dot_centroid(camproj::ConstU8Map(flat.data(), 40, 40), 20, 20, 5, 0.0, cx, cy));
}

TEST(Dots, RecentreKeepsPointsWithoutADotAndChecksItsArguments) {
  const camproj::RowMajorU8 img = dot_image(70.0, 50.0, 3.0);
  const camproj::ConstU8Map map(img.data(), img.rows(), img.cols());
  const double px[4] = {71.0, 51.0, 2.0, 2.0};
  const int r[2] = {8, 8};
  double out[4];
  dots::recentre_on_dots(map, px, r, 2, 20.0, out);
  EXPECT_NEAR(out[0], 70.0, 0.05);
  EXPECT_NEAR(out[1], 50.0, 0.05);
  EXPECT_EQ(out[2], 2.0);  // its window leaves the image
  EXPECT_EQ(out[3], 2.0);
  const int bad[2] = {8, -1};
  EXPECT_THROW(dots::recentre_on_dots(map, px, bad, 2, 20.0, out), std::invalid_argument);
  EXPECT_THROW(dots::recentre_on_dots(map, px, r, 2, INFINITY, out), std::invalid_argument);
}
