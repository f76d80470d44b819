// camproj::cloud without Python: the perception pipeline of seed §3.3-3.4 on an analytic
// scene (cpp/tests/scene.hpp), checked against the scene's own truth.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "camproj/cloud.hpp"
#include "scene.hpp"

namespace cloud = camproj::cloud;
using camproj::testing::Box;
using camproj::testing::make_scene;
using camproj::testing::Scene;

namespace {

struct Maps {
  camproj::RowMajorF raw, tab, bg;
  cloud::BackgroundCut cut;
};

Maps preprocess(const Scene& s) {
  Maps m;
  m.raw.resize(s.H, s.W);
  m.tab.resize(s.H, s.W);
  m.bg.resize(s.H, s.W);
  m.cut = cloud::preprocess_disparity(
      cloud::ConstFMap(s.depth_m.data(), s.H, s.W), s.K, s.plane, s.T_w_table,
      cloud::PreprocessParams{}, cloud::FMap(m.raw.data(), s.H, s.W),
      cloud::FMap(m.tab.data(), s.H, s.W), cloud::FMap(m.bg.data(), s.H, s.W));
  return m;
}

/// The coarse saliency mask of the boxes (factor 4): a block is on when it holds a box pixel.
camproj::RowMajorU8 box_mask(const Scene& s) {
  camproj::RowMajorU8 mask = camproj::RowMajorU8::Zero(s.H / 4, s.W / 4);
  for (int v = 0; v < s.H; ++v) {
    for (int u = 0; u < s.W; ++u) {
      if (s.hit(v, u) > 0) mask(v / 4, u / 4) = 1;
    }
  }
  return mask;
}

const std::vector<Box> kTwoBoxes = {{-0.15, 0.0, 0.10, 0.06, 0.08}, {0.12, 0.05, 0.06, 0.06, 0.12}};

}  // namespace

TEST(Cloud, PreprocessKeepsTheBoxesAndRemovesTheTable) {
  const Scene s = make_scene(kTwoBoxes);
  const Maps m = preprocess(s);
  int table = 0, boxes = 0;
  for (int v = 0; v < s.H; ++v) {
    for (int u = 0; u < s.W; ++u) {
      const float z = s.depth_m(v, u);
      ASSERT_FLOAT_EQ(m.raw(v, u), 1.f / z);  // disparity_raw = 1 / z
      if (s.hit(v, u) == 0) {
        ++table;
        EXPECT_EQ(m.tab(v, u), 0.f) << "table pixel kept at " << u << ", " << v;
      } else if (s.hit(v, u) > 0) {
        // a box pixel higher than the margin is kept by both rules (the boxes are inside
        // the workspace box)
        const Eigen::Vector3d X =
            z * Eigen::Vector3d((u - s.K(0, 2)) / s.K(0, 0), (v - s.K(1, 2)) / s.K(1, 1), 1.0);
        if (s.height(X) < 0.015) continue;  // the bottom rows of the side faces
        ++boxes;
        EXPECT_EQ(m.tab(v, u), m.raw(v, u));
        EXPECT_EQ(m.bg(v, u), m.raw(v, u));
      }
    }
  }
  EXPECT_GT(table, 200000);
  EXPECT_GT(boxes, 3000);
}

TEST(Cloud, TwoBoxesGiveTwoRegionsAndTheirFrames) {
  const Scene s = make_scene(kTwoBoxes);
  const Maps m = preprocess(s);
  const camproj::RowMajorU8 mask = box_mask(s);
  camproj::RowMajorI32 labels(s.H, s.W);
  const int n = cloud::segment_regions(cloud::ConstU8Map(mask.data(), mask.rows(), mask.cols()),
                                       cloud::ConstFMap(m.bg.data(), s.H, s.W), 150,
                                       cloud::I32Map(labels.data(), s.H, s.W));
  ASSERT_EQ(n, 2);
  // numbered in raster order of the first pixel; every label is one box's pixels
  for (int v = 0; v < s.H; ++v) {
    for (int u = 0; u < s.W; ++u) {
      if (labels(v, u) != 0) {
        EXPECT_GT(s.hit(v, u), 0);
      }
    }
  }

  cloud::VectorI64 offsets(n + 1);
  cloud::RegionScan scan;
  cloud::scan_region_points(cloud::ConstFMap(s.depth_m.data(), s.H, s.W), s.K,
                            cloud::ConstI32Map(labels.data(), s.H, s.W), n,
                            cloud::I64Map(offsets.data(), n + 1), scan);
  cloud::PointsF points(offsets(n), 3);
  cloud::fill_region_points(cloud::ConstI64Map(offsets.data(), n + 1), scan,
                            cloud::PointsMap(points.data(), points.rows(), 3));
  ASSERT_EQ(offsets(0), 0);

  camproj::RowMajorD mean(n, 3), axes(n, 9), eig(n, 3), p_pi(n, 3), x1(n, 3), x2(n, 3), w(n, 3),
      wp(n, 3), extent(n, 3);
  cloud::VectorI64 inliers(n);
  cloud::VectorB valid(n);
  cloud::ObjectFramesOut out{cloud::DMap(mean.data(), n, 3),   cloud::DMap(axes.data(), n, 9),
                             cloud::DMap(eig.data(), n, 3),    cloud::DMap(p_pi.data(), n, 3),
                             cloud::DMap(x1.data(), n, 3),     cloud::DMap(x2.data(), n, 3),
                             cloud::DMap(w.data(), n, 3),      cloud::DMap(wp.data(), n, 3),
                             cloud::DMap(extent.data(), n, 3), cloud::I64Map(inliers.data(), n),
                             cloud::BMap(valid.data(), n)};
  cloud::object_frames(cloud::ConstPointsMap(points.data(), points.rows(), 3),
                       cloud::ConstI64Map(offsets.data(), n + 1), s.plane, cloud::FrameParams{},
                       out);
  const Eigen::Vector3d N = s.plane.head<3>();
  const Eigen::Matrix3d R = s.T_w_table.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = s.T_w_table.block<3, 1>(0, 3);
  for (int i = 0; i < n; ++i) {
    ASSERT_TRUE(valid(i));
    // which box: the one whose footprint centre p_π lies nearest
    const Eigen::Vector3d pt = R.transpose() * (p_pi.row(i).transpose() - t);
    const Box* b = &kTwoBoxes[0];
    for (const Box& c : kTwoBoxes) {
      if (std::hypot(pt(0) - c.x, pt(1) - c.y) < std::hypot(pt(0) - b->x, pt(1) - b->y)) b = &c;
    }
    EXPECT_NEAR(pt(2), 0.0, 1e-9);  // p_π on the plane
    // only the faces the camera sees: the visible centroid lies near the footprint centre
    EXPECT_LT(std::hypot(pt(0) - b->x, pt(1) - b->y), 0.75 * std::max(b->sx, b->sy));
    const Eigen::Vector3d x3(axes(i, 2), axes(i, 5), axes(i, 8));
    EXPECT_GT(x3.dot(N), 0.8);                   // the up axis is near the table normal
    EXPECT_NEAR(extent(i, 2), b->height, 1e-4);  // max height: the box's top
    const Eigen::Vector3d wi = w.row(i).transpose(), wpi = wp.row(i).transpose();
    EXPECT_NEAR(wi.dot(N), 0.0, 1e-9);  // w in the table plane
    EXPECT_NEAR(wi.norm(), 1.0, 1e-9);
    EXPECT_NEAR(wpi.dot(N.cross(wi)), 1.0, 1e-9);  // w' = N × w
  }
}

TEST(Cloud, SmallRegionsAreDropped) {
  // three blobs in the mask (factor 4): 4 x 4 blocks (256 px) twice, 2 x 2 blocks (64 px)
  const int h = 30, w = 40, k = 4;
  camproj::RowMajorU8 mask = camproj::RowMajorU8::Zero(h, w);
  mask.block(2, 30, 4, 4).setOnes();  // first in raster order, though right of the others
  mask.block(10, 5, 2, 2).setOnes();
  mask.block(20, 10, 4, 4).setOnes();
  camproj::RowMajorF disp = camproj::RowMajorF::Constant(h * k, w * k, 1.f);
  camproj::RowMajorI32 labels(h * k, w * k);
  const int n = cloud::segment_regions(cloud::ConstU8Map(mask.data(), h, w),
                                       cloud::ConstFMap(disp.data(), h * k, w * k), 100,
                                       cloud::I32Map(labels.data(), h * k, w * k));
  ASSERT_EQ(n, 2);
  EXPECT_EQ(labels(2 * k, 30 * k), 1);  // the first in raster order
  EXPECT_EQ(labels(20 * k, 10 * k), 2);
  EXPECT_EQ(labels(10 * k, 5 * k), 0);  // 64 px < 100: dropped
  EXPECT_EQ(labels(0, 0), 0);
  EXPECT_EQ((labels.array() == 1).count(), 256);
}

TEST(Cloud, BadInputThrows) {
  const Scene s = make_scene({});
  Eigen::Vector4d bad = s.plane;
  bad(3) = -bad(3);  // camera under the table
  camproj::RowMajorF a(s.H, s.W), b(s.H, s.W), c(s.H, s.W);
  EXPECT_THROW(cloud::preprocess_disparity(
                   cloud::ConstFMap(s.depth_m.data(), s.H, s.W), s.K, bad, s.T_w_table,
                   cloud::PreprocessParams{}, cloud::FMap(a.data(), s.H, s.W),
                   cloud::FMap(b.data(), s.H, s.W), cloud::FMap(c.data(), s.H, s.W)),
               std::invalid_argument);
}
