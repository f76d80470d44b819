// camproj::raster without Python: seed §3.4's feedback bitmap (white anti-aliased segments
// on black) and the projection of designed vertices into the projector.
#include <gtest/gtest.h>

#include <cmath>

#include "camproj/raster.hpp"

namespace raster = camproj::raster;

TEST(Raster, ProjectIsThePinholeOfThePose) {
  raster::PointsD X(2, 3);
  X << 0.1, -0.2, 2.0, 0.0, 0.0, -1.0;  // the second is behind the projector
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T(0, 3) = 0.05;  // p_p = p_w + (0.05, 0, 0)
  Eigen::Matrix3d K;
  K << 1000.0, 0.0, 640.0, 0.0, 1000.0, 400.0, 0.0, 0.0, 1.0;
  raster::PixelsD px(2, 2);
  raster::project_to_projector(raster::ConstPointsMap(X.data(), 2, 3), T, K,
                               raster::PixelsMap(px.data(), 2, 2));
  EXPECT_DOUBLE_EQ(px(0, 0), 1000.0 * 0.15 / 2.0 + 640.0);
  EXPECT_DOUBLE_EQ(px(0, 1), 1000.0 * -0.2 / 2.0 + 400.0);
  EXPECT_TRUE(std::isnan(px(1, 0)) && std::isnan(px(1, 1)));
}

TEST(Raster, SegmentIsACapsuleWithAOnePixelRamp) {
  camproj::RowMajorU8 bitmap = camproj::RowMajorU8::Zero(40, 64);
  raster::SegmentsD seg(1, 4);
  seg << 10.0, 20.0, 50.0, 20.0;  // horizontal, v = 20
  raster::VectorD width(1);
  width << 4.0;  // r = 4 / 2 + 0.5 = 2.5: coverage = clip(2.5 - dist, 0, 1)
  raster::draw_segments(raster::U8Map(bitmap.data(), 40, 64),
                        raster::ConstSegmentsMap(seg.data(), 1, 4),
                        raster::ConstVectorDMap(width.data(), 1));
  EXPECT_EQ(bitmap(20, 30), 255);  // on the segment
  EXPECT_EQ(bitmap(21, 30), 255);  // dist 1
  EXPECT_EQ(bitmap(22, 30), 128);  // dist 2: floor(255 * 0.5 + 0.5)
  EXPECT_EQ(bitmap(18, 30), 128);
  EXPECT_EQ(bitmap(23, 30), 0);   // dist 3
  EXPECT_EQ(bitmap(20, 8), 128);  // the round cap, dist 2 from the end
  EXPECT_EQ(bitmap(20, 7), 0);
  EXPECT_EQ(bitmap(20, 52), 128);
  // the rows 18..22 of columns 10..50 are lit (255 within dist 1.5, 128 at dist 2)
  int lit = 0;
  for (int v = 0; v < 40; ++v) {
    for (int u = 0; u < 64; ++u) lit += bitmap(v, u) > 0;
  }
  EXPECT_EQ((bitmap.block(18, 10, 5, 41).array() > 0).count(), 5 * 41);
  EXPECT_GT(lit, 5 * 41);  // plus the caps
  EXPECT_LT(lit, 5 * 41 + 2 * 20);
}

TEST(Raster, DrawingTwiceChangesNothing) {
  camproj::RowMajorU8 a = camproj::RowMajorU8::Zero(100, 120);
  raster::SegmentsD seg(3, 4);
  seg << 5.5, 7.25, 100.0, 80.0, 60.0, 10.0, 20.0, 90.0, 0.0, 50.0, 119.0, 50.0;
  raster::VectorD width(3);
  width << 3.0, 6.5, 1.0;
  const auto draw = [&](camproj::RowMajorU8& b) {
    raster::draw_segments(raster::U8Map(b.data(), b.rows(), b.cols()),
                          raster::ConstSegmentsMap(seg.data(), 3, 4),
                          raster::ConstVectorDMap(width.data(), 3));
  };
  draw(a);
  camproj::RowMajorU8 b = a;
  draw(b);
  EXPECT_TRUE((a.array() == b.array()).all());
  EXPECT_GT((a.array() == 255).count(), 300);
}
