// Hole filling of recorded depth: step 2 of the depth-only path (camproj.perception.support,
// docs/recorded.md). A blind patch on a shiny face would cut the seed's Sec. 3.3 region of
// an object in two (seed 000, the segmentation of the depth map); a hole whose rim fits one
// plane is filled from it, a hole beside a depth jump stays a hole.
//
// fill_surface_holes, on a row-major float32 depth map (metres):
// 1. Holes: the 8-connected regions of pixels with z <= 0 (NaN is neither a hole nor a
//    reading, z > 0 a reading), numbered 1, 2, ... in raster order of their first pixel
//    (one union-find raster pass whose roots are set minima).
// 2. A hole is a candidate when it has at most max_hole_px pixels and its bounding box
//    touches no image border. Its rim: the readings within 2 px (Chebyshev) of it; a
//    reading within 2 px of several candidates belongs to the largest and the smallest
//    of their numbers (the two 5x5 dilations of the numpy twin).
// 3. Per candidate, the least-squares plane z = a u + b v + c of its rim (Hartley and
//    Zisserman, Multiple View Geometry, 2nd ed., Sec. A5.1: normal equations M x = r, the
//    sums in double, accumulated over the rim in raster order, the second owners after
//    all first owners: the order of the twin's np.bincount, so the sums are equal bit for
//    bit); a fit is good with >= 6 readings and |det M| > 1e-9; solved by LU with partial
//    pivoting. Refit over the rim readings with |a u + b v + c - z| < 5 hole_fit_rms_m.
// 4. Filled when both fits are good, the refit kept >= max(6, 0.9 count) readings and its
//    RMS residual is <= hole_fit_rms_m: each hole pixel takes float(a u + b v + c) of the
//    refit; every other pixel is copied.
#pragma once

#include <cstdint>

#include "camproj/image.hpp"

namespace camproj::holes {

/// What one call did (the binding returns only the filled map; tests read these).
struct HoleFillStats {
  std::int64_t holes = 0;       // 8-connected hole regions
  std::int64_t candidates = 0;  // small enough and off the border
  std::int64_t filled = 0;      // holes filled
  std::int64_t filled_px = 0;   // pixels filled
};

/// `out` = `depth_m` with the surface holes filled (header comment). out may not alias
/// depth_m. Throws std::invalid_argument on a shape mismatch, max_hole_px < 0,
/// hole_fit_rms_m not finite and >= 0, or a +inf depth. Buffers are kept per thread: a
/// warm call on a frame no larger than the last allocates nothing.
HoleFillStats fill_surface_holes(const ConstFMap& depth_m, int max_hole_px, double hole_fit_rms_m,
                                 FMap out);

}  // namespace camproj::holes
