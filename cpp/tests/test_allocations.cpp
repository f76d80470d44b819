// No per-call allocation in the per-frame kernels (issue #18): each kernel is called once
// to warm its per-thread workspace, then the global operator new of this test binary
// counts the allocations of a second call on the same input, which must be none.
// (Replacing operator new here counts every allocation in the binary; only the window
// between arm() and disarm() is read.)
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>

#include "camproj/coersu.hpp"
#include "camproj/holes.hpp"
#include "camproj/plane.hpp"
#include "camproj/raster.hpp"
#include "camproj/saliency.hpp"
#include "camproj/track.hpp"

namespace {

std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};

void arm() {
  g_allocations = 0;
  g_counting = true;
}

long disarm() {
  g_counting = false;
  return g_allocations.load();
}

}  // namespace

void* operator new(std::size_t n) {
  if (g_counting) ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {

constexpr int H = 240, W = 320;

/// Grey levels of a smooth pattern with a few bright discs (an RGB or grey frame).
std::uint8_t level(int x, int y, int c) {
  const double v = 120.0 + 50.0 * std::sin(0.05 * x + 0.3 * c) * std::cos(0.07 * y);
  const double dx = x - 100.0 - 40.0 * c, dy = y - 120.0;
  return static_cast<std::uint8_t>(dx * dx + dy * dy < 900.0 ? 230.0 : v);
}

TEST(Allocations, ArrowFeaturesSecondCallAllocatesNothing) {
  camproj::RowMajorU8 diff = camproj::RowMajorU8::Zero(H, W);
  camproj::raster::SegmentsD segs(3, 4);
  segs << 170, 110, 66.6, 72.4, 170, 110, 141.1, 75.5, 170, 110, 125.7, 117.8;
  camproj::raster::VectorD widths = camproj::raster::VectorD::Constant(3, 4.0);
  camproj::raster::draw_segments(camproj::raster::U8Map(diff.data(), H, W),
                                 camproj::raster::ConstSegmentsMap(segs.data(), 3, 4),
                                 camproj::raster::ConstVectorDMap(widths.data(), 3));
  const camproj::track::ArrowParams p;
  ASSERT_TRUE(camproj::track::arrow_features(diff.data(), H, W, p).ok);
  arm();
  const bool ok = camproj::track::arrow_features(diff.data(), H, W, p).ok;
  EXPECT_EQ(disarm(), 0);
  EXPECT_TRUE(ok);
}

TEST(Allocations, CoersuSegmentAndMismatchSecondCallAllocateNothing) {
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(H) * W * 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int c = 0; c < 3; ++c)
        rgb[(static_cast<std::size_t>(y) * W + x) * 3 + c] = level(x, y, c);
  std::vector<std::int32_t> labels(static_cast<std::size_t>(H) * W);
  std::vector<std::uint8_t> edges(labels.size()), truth(labels.size(), 0);
  const camproj::ConstU8Map in(rgb.data(), H, 3 * W);
  const camproj::coersu::SegmentParams p;
  auto run = [&] {
    camproj::coersu::segment(in, p, camproj::I32Map(labels.data(), H, W),
                             camproj::U8Map(edges.data(), H, W));
    return camproj::coersu::edge_mismatch(camproj::ConstU8Map(edges.data(), H, W),
                                          camproj::ConstU8Map(truth.data(), H, W), 1);
  };
  const long long first = run();
  arm();
  const long long second = run();
  EXPECT_EQ(disarm(), 0);
  EXPECT_EQ(first, second);
}

TEST(Allocations, FlyingPixelFilterSecondCallAllocatesNothing) {
  camproj::RowMajorF z(H, W), out(H, W);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) z(y, x) = (x / 17 + y / 13) % 5 == 0 ? 0.0f : 0.8f + 0.001f * x;
  const camproj::ConstFMap zin(z.data(), H, W);
  camproj::plane::remove_flying_pixels(zin, 0.006f, 0.01f, 2, camproj::FMap(out.data(), H, W));
  arm();
  camproj::plane::remove_flying_pixels(zin, 0.006f, 0.01f, 2, camproj::FMap(out.data(), H, W));
  EXPECT_EQ(disarm(), 0);
}

TEST(Allocations, HoleFillingSecondCallAllocatesNothing) {
  camproj::RowMajorF z(H, W), out(H, W);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const bool hole = (x * 7 + y * 13) % 61 == 0 || (x > 200 && x < 206 && y > 50 && y < 58);
      z(y, x) = hole ? 0.0f : (x < 160 ? 0.9f + 0.0005f * x : 1.2f);
    }
  }
  const camproj::ConstFMap zin(z.data(), H, W);
  const auto first =
      camproj::holes::fill_surface_holes(zin, 2500, 0.006, camproj::FMap(out.data(), H, W));
  ASSERT_GT(first.filled, 0);
  arm();
  camproj::holes::fill_surface_holes(zin, 2500, 0.006, camproj::FMap(out.data(), H, W));
  EXPECT_EQ(disarm(), 0);
}

TEST(Allocations, SaliencySecondCallAllocatesNothing) {
  camproj::RowMajorU8 rgb(H, 3 * W);
  camproj::RowMajorF disp(H, W), sal(H / 4, W / 4), cons(4 * (H / 4), W / 4);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      for (int c = 0; c < 3; ++c) rgb(y, 3 * x + c) = level(x, y, c);
      disp(y, x) = level(x, y, 0) > 200 ? 1.5f : 0.0f;
    }
  }
  std::array<float, camproj::saliency::kFeatures> weights{};
  auto run = [&] {
    camproj::saliency::saliency(camproj::ConstU8Map(rgb.data(), H, 3 * W),
                                camproj::ConstFMap(disp.data(), H, W), 0.5,
                                camproj::FMap(sal.data(), H / 4, W / 4),
                                camproj::FMap(cons.data(), 4 * (H / 4), W / 4), weights);
  };
  run();
  arm();
  run();
  EXPECT_EQ(disarm(), 0);
}

TEST(Allocations, KltSecondCallAllocatesNothing) {
  std::vector<std::uint8_t> a(static_cast<std::size_t>(H) * W), b(a.size());
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      a[static_cast<std::size_t>(y) * W + x] = level(x, y, 1);
      b[static_cast<std::size_t>(y) * W + x] = level(x - 2, y + 1, 1);
    }
  }
  const double pts[8] = {80, 60, 200, 90, 150, 170, 260, 200};
  double out[8], err[4];
  bool status[4];
  const camproj::track::KltParams p;
  camproj::track::klt_track(a.data(), b.data(), H, W, pts, 4, p, out, status, err);
  arm();
  camproj::track::klt_track(a.data(), b.data(), H, W, pts, 4, p, out, status, err);
  EXPECT_EQ(disarm(), 0);
}

}  // namespace
