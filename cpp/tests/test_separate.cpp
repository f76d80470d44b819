// camproj::separate without Python: one salient region holding two boxes that touch in the
// image (the nearer hides the lower part of the farther) is split by their footprints on the
// table (seed §3.3-3.4's regions, its occlusion failure case of Table I).
#include <gtest/gtest.h>

#include <map>

#include "camproj/separate.hpp"
#include "scene.hpp"

namespace sep = camproj::separate;
using camproj::testing::make_scene;
using camproj::testing::Scene;

TEST(Separate, TwoBoxesTouchingInTheImageAreSplit) {
  // A far box and a lower, nearer one 5 cm in front of it on the table (table-frame y
  // grows away from the camera); from the camera, 0.6 m up, the near box's top edge hides
  // the foot of the far one.
  const Scene s = make_scene({{0.0, 0.10, 0.08, 0.08, 0.08}, {0.0, -0.02, 0.06, 0.06, 0.05}});
  camproj::RowMajorI32 labels = (s.hit.array() > 0).cast<std::int32_t>();  // one region
  // the two boxes touch in the image: some far-box pixel has a near-box pixel below it
  bool touch = false;
  for (int v = 0; v + 1 < s.H && !touch; ++v) {
    for (int u = 0; u < s.W; ++u) touch |= s.hit(v, u) == 1 && s.hit(v + 1, u) == 2;
  }
  ASSERT_TRUE(touch);

  camproj::RowMajorI32 out(s.H, s.W);
  const int m = sep::separate_regions(sep::ConstFMap(s.depth_m.data(), s.H, s.W), s.K, s.plane,
                                      sep::ConstI32Map(labels.data(), s.H, s.W), 1,
                                      sep::SeparateParams{}, sep::I32Map(out.data(), s.H, s.W));
  ASSERT_EQ(m, 2);
  // each output label is (almost) one box: count box ids per label
  std::map<int, std::map<int, int>> count;
  for (int v = 0; v < s.H; ++v) {
    for (int u = 0; u < s.W; ++u) {
      if (labels(v, u) != 0) ++count[out(v, u)][s.hit(v, u)];
    }
  }
  for (int l = 1; l <= 2; ++l) {
    const auto& c = count[l];
    int total = 0, best = 0;
    for (const auto& [id, n] : c) {
      total += n;
      best = std::max(best, n);
    }
    EXPECT_GT(best, 0.98 * total) << "label " << l;
  }
  // numbered by first pixel in raster order: the far box (higher in the image) is 1
  EXPECT_GT(count[1][1], count[1][2]);
  EXPECT_GT(count[2][2], count[2][1]);
}

TEST(Separate, OneBoxStaysOne) {
  const Scene s = make_scene({{0.05, 0.0, 0.12, 0.08, 0.10}});
  camproj::RowMajorI32 labels = (s.hit.array() > 0).cast<std::int32_t>();
  camproj::RowMajorI32 out(s.H, s.W);
  const int m = sep::separate_regions(sep::ConstFMap(s.depth_m.data(), s.H, s.W), s.K, s.plane,
                                      sep::ConstI32Map(labels.data(), s.H, s.W), 1,
                                      sep::SeparateParams{}, sep::I32Map(out.data(), s.H, s.W));
  EXPECT_EQ(m, 1);
  EXPECT_TRUE(((out.array() != 0) == (labels.array() != 0)).all());
}
