// fill_surface_holes (camproj/holes.hpp): holes inside one plane filled exactly from it,
// holes on the border, too large or across a depth step kept, the holes numbered and
// counted, bad arguments refused.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "camproj/holes.hpp"

namespace {

using camproj::ConstFMap;
using camproj::FMap;
using camproj::RowMajorF;
using camproj::holes::fill_surface_holes;

/// A tilted plane z = 0.8 + 0.001 u + 0.0005 v (metres).
RowMajorF tilted(int H, int W) {
  RowMajorF z(H, W);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) z(v, u) = 0.8f + 0.001f * u + 0.0005f * v;
  return z;
}

TEST(Holes, HoleInsideAPlaneIsFilledFromIt) {
  RowMajorF z = tilted(40, 60), out(40, 60);
  const RowMajorF truth = z;
  for (int v = 10; v < 15; ++v)
    for (int u = 20; u < 26; ++u) z(v, u) = 0.0f;
  z(30, 40) = -1.0f;  // a second, one-pixel hole
  const auto st =
      fill_surface_holes(ConstFMap(z.data(), 40, 60), 2500, 0.006, FMap(out.data(), 40, 60));
  EXPECT_EQ(st.holes, 2);
  EXPECT_EQ(st.candidates, 2);
  EXPECT_EQ(st.filled, 2);
  EXPECT_EQ(st.filled_px, 31);
  for (int v = 0; v < 40; ++v)
    for (int u = 0; u < 60; ++u) EXPECT_NEAR(out(v, u), truth(v, u), 2e-6f) << v << "," << u;
}

TEST(Holes, BorderLargeAndSteppedHolesStay) {
  RowMajorF z = tilted(50, 80), out(50, 80);
  for (int v = 0; v < 50; ++v)
    for (int u = 40; u < 80; ++u) z(v, u) -= 0.3f;  // a 30 cm step at u = 40
  for (int u = 5; u < 9; ++u) z(0, u) = 0.0f;       // on the border
  for (int v = 20; v < 30; ++v)
    for (int u = 10; u < 20; ++u) z(v, u) = 0.0f;  // 100 px
  for (int v = 40; v < 44; ++v)
    for (int u = 38; u < 42; ++u) z(v, u) = 0.0f;  // across the step
  const auto st =
      fill_surface_holes(ConstFMap(z.data(), 50, 80), 99, 0.006, FMap(out.data(), 50, 80));
  EXPECT_EQ(st.holes, 3);
  EXPECT_EQ(st.candidates, 1);  // the stepped one: small and inside
  EXPECT_EQ(st.filled, 0);
  for (int v = 0; v < 50; ++v)
    for (int u = 0; u < 80; ++u) EXPECT_EQ(out(v, u), z(v, u));
  const auto big =
      fill_surface_holes(ConstFMap(z.data(), 50, 80), 100, 0.006, FMap(out.data(), 50, 80));
  EXPECT_EQ(big.filled, 1);
  EXPECT_GT(out(25, 15), 0.0f);
}

TEST(Holes, EightConnectedDiagonalIsOneHole) {
  RowMajorF z = tilted(20, 20), out(20, 20);
  for (int i = 5; i < 12; ++i) z(i, i) = 0.0f;  // a diagonal line: one 8-connected hole
  z(5, 14) = 0.0f;
  z(6, 13) = 0.0f;  // an anti-diagonal pair joined through the row above (NE)
  const auto st =
      fill_surface_holes(ConstFMap(z.data(), 20, 20), 2500, 0.006, FMap(out.data(), 20, 20));
  EXPECT_EQ(st.holes, 2);
  EXPECT_EQ(st.filled, 2);
}

TEST(Holes, BadArgumentsThrow) {
  RowMajorF z = tilted(8, 8), out(8, 8), small(4, 8);
  const ConstFMap zin(z.data(), 8, 8);
  EXPECT_THROW(fill_surface_holes(zin, -1, 0.006, FMap(out.data(), 8, 8)), std::invalid_argument);
  EXPECT_THROW(fill_surface_holes(zin, 10, std::nan(""), FMap(out.data(), 8, 8)),
               std::invalid_argument);
  EXPECT_THROW(fill_surface_holes(zin, 10, -0.1, FMap(out.data(), 8, 8)), std::invalid_argument);
  EXPECT_THROW(fill_surface_holes(zin, 10, 0.006, FMap(small.data(), 4, 8)), std::invalid_argument);
  z(3, 3) = std::numeric_limits<float>::infinity();
  EXPECT_THROW(fill_surface_holes(zin, 10, 0.006, FMap(out.data(), 8, 8)), std::invalid_argument);
}

}  // namespace
