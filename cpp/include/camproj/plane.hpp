// Support plane from depth alone: the table or floor of a recorded RGB-D frame when no
// projector calibration gives it (seed §3.2 finds π from projected checkerboard corners;
// without a projector the corners are not there, so the plane is found in the depth map).
//
// Conventions as in cloud.hpp: row-major depth (metres, valid when finite and > 0), pixel
// (u, v) centred at image coordinate (u, v), K = [[fx,0,cx],[0,fy,cy],[0,0,1]], camera x
// right, y down, z forward; the result plane = [nx, ny, nz, d] with |N| = 1 and d > 0 (N
// toward the camera), so h(X) = N·X + d is the height above the plane.
//
// fit_support_plane, in double arithmetic throughout:
// 1. Sample cloud S: the pixels (u, v) with u, v multiples of stride_px, in raster order,
//    with a valid depth z: X = (z a_u, z b_v, z), a_u = (u - cx) / fx, b_v = (v - cy) / fy.
// 2. RANSAC (Fischler and Bolles, CACM 1981) over S: `iterations` hypotheses, each from
//    three indices drawn as splitmix64(seed) % |S| (Steele, Lea and Flood, OOPSLA 2014;
//    the numpy twin draws the same). Draws with a repeated index are skipped. The plane
//    through p0, p1, p2: n = (p1 - p0) × (p2 - p0) (component by component, in that order),
//    skipped when |n| < 1e-12; n /= |n|; d = -(n·p0); flipped so that d >= 0. "Below the
//    camera": a hypothesis is skipped unless ny <= max_normal_y (the camera's image-down
//    axis points into the plane, so a wall faced square-on or a ceiling never wins; the
//    default -0.5 takes a camera looking down at the support by at most 60°). Its
//    score: the points of S with |nx x + ny y + nz z + d| < inlier_m; the first hypothesis
//    with the most wins (the dominant plane below the camera). The loop stops early, after
//    adaptive_iterations(best score / |S|, confidence, iterations) hypotheses (counted
//    from the first, skipped ones included), recomputed at each new best.
// 3. Refinement (seed §3.2: the plane is the null space of the stacked points, by SVD),
//    refine_iterations times: over the valid pixels of every 2nd row and column (every
//    pass but the last) or of the full image (the last pass), the inliers of the
//    current plane (|h| < inlier_m) give their centroid m and covariance C = (1/k) Σ
//    (X - m)(X - m)ᵀ (accumulated about the shift point -d N of the current plane); the
//    new N is C's eigenvector of least eigenvalue (Eigen SelfAdjointEigenSolver), which is
//    the last right singular vector of the centred stacked points; d = -(N·m), signed d > 0.
//    The inlier test of a pass is evaluated as |z (f(nx a_u) + (ny b_v + nz)) + d| (the
//    same plane, its products grouped per column and per row). The sums run in four
//    lanes: the k-th pixel of a row the pass reads goes to lane k mod 4, each lane sums in
//    raster order, and the four lanes are added in lane order at the end of the pass
//    (cpp/src/plane_rows.hpp: one AVX2 register where the CPU has it, a plain loop
//    elsewhere, the same bits; issue #18: 17.2M instructions a call on a recorded Kinect
//    frame before, 6.4M after). The order is not the numpy twin's (pairwise sums), so the
//    planes agree to rounding, and the inlier counts to the pixels that rounding moves
//    across the threshold.
//    A pass with fewer than 3 inliers stops the refinement.
// Result: found (a hypothesis won), plane, hypothesis_inliers (its score over S), inliers
// (k of the last refinement pass, over the full image) and rms_m (sqrt of the least
// eigenvalue: the RMS distance of those inliers to the refined plane).
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "camproj/image.hpp"

namespace camproj::plane {

struct PlaneFitParams {
  int stride_px = 8;
  int iterations = 100;  // in [1, 100000]
  double inlier_m = 0.01;
  double max_normal_y = -0.5;
  int refine_iterations = 2;  // in [0, 100]
  std::uint64_t seed = 0;
  double confidence = 0.999;
};

struct PlaneFit {
  bool found = false;
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();
  std::int64_t hypothesis_inliers = 0;
  std::int64_t inliers = 0;
  double rms_m = 0.0;
};

/// splitmix64: the generator of the RANSAC draws (state advanced, next value returned).
std::uint64_t splitmix64_next(std::uint64_t& state);

/// The adaptive RANSAC stop (Hartley and Zisserman, Multiple View Geometry, 2nd ed.,
/// Sec. 4.7.1): the hypotheses needed for a sample of 3 inliers with probability
/// `confidence` when a fraction w of the points are inliers, ceil(log(1 - c) /
/// log(1 - w³)), at least 1 and at most `cap`.
int adaptive_iterations(double inlier_fraction, double confidence, int cap);

/// Raises std::invalid_argument for a bad K or a non-positive stride / threshold.
PlaneFit fit_support_plane(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                           const PlaneFitParams& params);

/// The flying-pixel and speckle filter of the depth-only path (camproj.perception.support,
/// step 1; docs/recorded.md): before a plane is fitted to a recorded depth map, readings
/// that sit on no surface are dropped. In float32, with z' = z where z is finite and > 0
/// (a reading) and 0 elsewhere (a hole, also outside the image):
///   tol = max(float(support_abs_m), float(support_rel) * z'),
///   for each of the 8 neighbours n with z'(n) > 0: it agrees when |z'(n) - z'| <= tol;
///   out = z' when z' > 0 and (at least min_support neighbours agree, or none disagrees),
///   else 0.
/// A flying pixel, mixed between a near border and the surface behind, agrees with neither
/// side; a lone reading among holes disagrees with nothing and stays. out may not alias
/// depth_m. Throws std::invalid_argument on a shape mismatch, tolerances that are not
/// finite and >= 0, or min_support outside [0, 8]. Buffers are kept per thread.
void remove_flying_pixels(const ConstFMap& depth_m, float support_abs_m, float support_rel,
                          int min_support, FMap out);

}  // namespace camproj::plane
