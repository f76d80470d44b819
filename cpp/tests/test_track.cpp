// camproj::track without Python: the arrow's four points from a difference image (seed
// §4.3) and pyramidal Lucas-Kanade tracking (seed §5.3) of a known sub-pixel translation.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "camproj/raster.hpp"
#include "camproj/track.hpp"
#include "scene.hpp"

namespace track = camproj::track;
namespace raster = camproj::raster;

namespace {

constexpr int H = 240, W = 320;

/// A smooth random texture (tests/test_track.py's): 40 plane waves of random direction,
/// frequency |f| <= 0.25 rad/px per axis, phase and amplitude, grey levels ~[20, 235].
struct Texture {
  std::vector<double> fx, fy, ph, amp;
  explicit Texture(std::uint64_t seed) {
    camproj::testing::Rng rng(seed);
    for (int k = 0; k < 40; ++k) {
      fx.push_back(rng.uniform(-0.25, 0.25));
      fy.push_back(rng.uniform(-0.25, 0.25));
      ph.push_back(rng.uniform(0.0, 6.283185307179586));
      amp.push_back(rng.uniform(5.0, 15.0));
    }
  }
  double operator()(double u, double v) const {
    double f = 128.0;
    for (std::size_t k = 0; k < fx.size(); ++k)
      f += amp[k] * std::sin(fx[k] * u + fy[k] * v + ph[k]);
    return f * 0.6 + 51.0;
  }
  std::vector<std::uint8_t> image(double shift_u, double shift_v) const {
    std::vector<std::uint8_t> img(static_cast<std::size_t>(H) * W);
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) {
        const double f = (*this)(u - shift_u, v - shift_v);
        img[static_cast<std::size_t>(v) * W + u] =
            static_cast<std::uint8_t>(std::lround(std::min(255.0, std::max(0.0, f))));
      }
    }
    return img;
  }
};

Eigen::Vector2d rot(const Eigen::Vector2d& u, double deg) {
  const double t = deg * 3.141592653589793 / 180.0;
  return {std::cos(t) * u(0) - std::sin(t) * u(1), std::sin(t) * u(0) + std::cos(t) * u(1)};
}

double cross(const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
  return p(0) * q(1) - p(1) * q(0);
}

}  // namespace

TEST(Track, KltFollowsASubPixelTranslation) {
  const Texture tex(3);
  const double du = 2.35, dv = -1.6;
  const std::vector<std::uint8_t> prev = tex.image(0.0, 0.0), next = tex.image(du, dv);
  std::vector<double> pts;
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 4; ++i) {
      pts.push_back(60.0 + 60.0 * i + 0.3 * j);
      pts.push_back(60.0 + 55.0 * j + 0.7);
    }
  }
  const int n = static_cast<int>(pts.size() / 2);
  std::vector<double> out(2 * n), err(n);
  std::unique_ptr<bool[]> status(new bool[n]);
  track::klt_track(prev.data(), next.data(), H, W, pts.data(), n, track::KltParams{}, out.data(),
                   status.get(), err.data());
  for (int i = 0; i < n; ++i) {
    ASSERT_TRUE(status[i]) << "point " << i;
    EXPECT_NEAR(out[2 * i], pts[2 * i] + du, 0.05) << "point " << i;
    EXPECT_NEAR(out[2 * i + 1], pts[2 * i + 1] + dv, 0.05) << "point " << i;
    EXPECT_LT(err[i], 2.0);  // mean |A - B| in grey levels: the rounding of the images
  }
}

TEST(Track, ArrowFeaturesFindTheDrawnArrow) {
  // the arrow of seed §4.3: shaft ab, head strokes ac, ad at ±30° from it, meeting at a
  const Eigen::Vector2d a(170.0, 110.0);
  const Eigen::Vector2d ub = rot(Eigen::Vector2d(1.0, 0.0), 200.0);
  const Eigen::Vector2d b = a + 110.0 * ub;
  Eigen::Vector2d c = a + 45.0 * rot(ub, 30.0), d = a + 45.0 * rot(ub, -30.0);
  if (cross(b - a, c - a) > 0) std::swap(c, d);  // c: (b - a) x (c - a) < 0 (track.hpp)
  camproj::RowMajorU8 diff = camproj::RowMajorU8::Zero(H, W);
  raster::SegmentsD segs(3, 4);
  segs << a(0), a(1), b(0), b(1), a(0), a(1), c(0), c(1), a(0), a(1), d(0), d(1);
  raster::VectorD widths = raster::VectorD::Constant(3, 4.0);
  raster::draw_segments(raster::U8Map(diff.data(), H, W),
                        raster::ConstSegmentsMap(segs.data(), 3, 4),
                        raster::ConstVectorDMap(widths.data(), 3));
  const track::ArrowFeatures f = track::arrow_features(diff.data(), H, W, track::ArrowParams{});
  ASSERT_TRUE(f.ok) << f.reason;
  EXPECT_LT((f.a - a).norm(), 1.5);
  EXPECT_LT((f.b - b).norm(), 3.0);
  EXPECT_LT((f.c - c).norm(), 3.0);
  EXPECT_LT((f.d - d).norm(), 3.0);
}

TEST(Track, NoArrowInAnEmptyImage) {
  const camproj::RowMajorU8 diff = camproj::RowMajorU8::Zero(H, W);
  const track::ArrowFeatures f = track::arrow_features(diff.data(), H, W, track::ArrowParams{});
  EXPECT_FALSE(f.ok);
  EXPECT_FALSE(f.reason.empty());
}
