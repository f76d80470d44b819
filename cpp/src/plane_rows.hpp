// Private to the core (cpp/src/plane.cpp and its C++ test): the row kernel of the support
// plane's refinement (camproj/plane.hpp, step 3).
//
// moments_row_* sum one row of n pixels (n a multiple of kLanes: the caller pads the row
// with holes, z = 0): pixel u0 + l of each block of kLanes goes to lane l, so each lane sums
// its own pixels in raster order, and the caller adds the lanes in lane order. Per pixel the
// operations are those of the plain loop, each one IEEE double operation (no contraction:
// -ffp-contract=off), so the AVX2 version (the four lanes in one register) and the plain one
// give the same bits. acc[0..2]: Σ dX, acc[3..8]: Σ dX dXᵀ (xx, xy, xz, yy, yz, zz),
// acc[9]: the count; dX = X - c0, X = (z a_u, z b_v, z), over the inliers (z finite and
// > 0, |z (na_u + nb) + d| < inlier_m); other pixels add 0.
#pragma once

#include "simd.hpp"

namespace camproj::plane::detail {

constexpr int kLanes = 4;
constexpr int kMoments = 10;
using Lanes = double[kMoments][kLanes];

struct RowArgs {
  double bv, nb, d, inlier_m, c0x, c0y, c0z;
};

using MomentsRow = void (*)(const float* z, const double* a, const double* na, int n,
                            const RowArgs& r, Lanes& acc);

/// Branches per pixel: the baseline for any CPU.
void moments_row_plain(const float* z, const double* a, const double* na, int n, const RowArgs& r,
                       Lanes& acc);

#if CAMPROJ_AVX2
/// Four lanes per register (AVX2, no FMA); the caller checks that the CPU has AVX2.
void moments_row_avx2(const float* z, const double* a, const double* na, int n, const RowArgs& r,
                      Lanes& acc);
#endif

/// The row kernel for this CPU: AVX2 where the CPU (and OS) support it, unless
/// CAMPROJ_PLANE_ISA=baseline in the environment.
MomentsRow moments_row();

}  // namespace camproj::plane::detail
