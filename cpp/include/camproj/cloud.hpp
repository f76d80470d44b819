// Point-cloud kernels of the perception pipeline: pre-processing of the disparity map,
// segmentation of the salient regions, their camera-frame points, and object frames.
//
// Seed §3.2 (table plane π), §3.3 (table and background removal of the disparity map,
// Mᵢᵀπ ≤ 0; histogram maximum; range threshold), §3.4 (Mahalanobis outlier removal with
// threshold T, PCA axes, p_π, x_πi = N_π × (x_i × N_π), Eq. (2) for w, w′ = N_π × w).
//
// Conventions: row-major images, pixel (u, v) centred at image coordinate (u, v), camera
// optical frame x right, y down, z forward; K = [[fx,0,cx],[0,fy,cy],[0,0,1]]. A depth is
// valid when finite and > 0 (0, negative or non-finite = hole). The table plane is
// plane = [nx, ny, nz, d] with a unit normal N_π = (nx, ny, nz) pointing toward the camera
// side (d > 0), so that h(X) = N_π·X + d is the height of a camera-frame point X above the
// table, in metres (the seed's Mᵢᵀπ with π scaled so). T_w_table is the table frame in the
// camera frame (p_w = T_w_table p_table): rigid, its z axis = N_π, its origin on the plane.
//
// 1. preprocess_disparity, per pixel (u, v) with a valid depth z (float arithmetic, the
//    per-column / per-row constants computed in double and rounded to float once):
//      a_u = (u - cx) / fx, b_v = (v - cy) / fy, X = z (a_u, b_v, 1)
//      disparity_raw = 1 / z (1/m; 0 for holes)
//      h = z * (f(nx a_u) + f(ny b_v + nz)) + f(d)                       (height above π)
//      table rule (seed §3.3, Mᵢᵀπ ≤ 0 with a margin): h <= table_margin_m -> 0
//      table-frame x_t = z * (f(R00 a_u) + f(R10 b_v + R20)) - f((Rᵀt)_0), y_t likewise
//      with the column 1 of R (T_w_table = [R t; 0 1], p_table = Rᵀ (X - t)).
//    Background removal on the table-removed map, (a) then (b) (the two zeroings commute;
//    (a)'s histogram is taken on the table-removed map, before (b)):
//    (a) the seed's histogram maximum: over the nonzero values of disparity_table_removed,
//        mn = min, mx = max (as double), bins = histogram_bins, scale = bins / (mx - mn),
//        bin(v) = min(int((v - mn) * scale), bins - 1) (all in bin 0 when mx == mn). The
//        peak is the first fullest bin, its upper edge e = mn + (peak + 1) * (mx - mn) /
//        bins (e = mx when mx == mn). The workspace box [x range] x [y range] x
//        [0, max_height_m] of the table frame has 8 corners; carried into the camera frame,
//        their largest z is Zmax and the smallest disparity a workspace point can have is
//        dmin = 1 / Zmax (+inf when Zmax <= 0). When e < dmin the peak is the background
//        wall (the whole peak bin lies beyond the workspace) and every pixel with disparity
//        <= e (the float widened to double) is removed. Otherwise (a) removes nothing. A
//        wall seen head-on falls in one bin and goes whole; a wall seen obliquely spreads
//        over many bins and (a) takes only its part beyond the peak's edge, (b) the rest.
//    (b) the seed's "maximum range / reachable space of the robot": a pixel is kept only
//        inside the workspace box: x_lo <= x_t <= x_hi, y_lo <= y_t <= y_hi, h <=
//        max_height_m (h, the height of the table rule, stands for the table-frame z; its
//        lower bound is the table rule's). Given a consistent plane / T_w_table every pixel
//        (a) removes is outside that box too, so (b) alone decides the final map; (a) is
//        kept as the seed states it and reported in BackgroundCut.
// 2. segment_regions: region pixel = saliency_mask[v / k][u / k] != 0 and disparity > 0
//    (nearest upsampling by the integer factor k); 8-connected components by
//    cv::connectedComponents, run on the bounding window of the saliency mask only (no
//    region pixel lies outside it); the WithStats variant is not used: it also builds the
//    statistics of the background label over every pixel, which costs more than the
//    labelling itself, so the areas and first pixels are counted here over the labelled
//    pixels. Components with fewer than min_area_px pixels are dropped; the others are
//    numbered 1..n in the raster order of their first pixel (OpenCV's own numbering
//    follows its block scan, not that order). OpenCV may run the labelling on its thread
//    pool (cv::getNumThreads(), of the OpenCV that camproj._core links).
// 3. region_points: X = z * (f(a_u), f(b_v), 1) (float) for every labelled pixel with a
//    valid depth, grouped by label 1..n, raster order within a label; offsets[0] = 0,
//    label i's points are points[offsets[i-1]:offsets[i]].
// 4. object_frames, per region O with m points (double arithmetic):
//    - mean μ and covariance Σ = (1/m) Σ (p - μ)(p - μ)ᵀ of O; Σ_r = Σ + λ I with
//      λ = 1e-6 tr(Σ) / 3 + 1e-12 m² (regularises a singular covariance: a flat or
//      single-point region; it changes no distance measurably otherwise);
//      D_m(p)² = (p - μ)ᵀ Σ_r⁻¹ (p - μ); inliers Ō = {p : D_m(p) < T} (one pass).
//    - mean μ̄ and covariance (1/|Ō|) of Ō; eigen-decomposition (Eigen
//      SelfAdjointEigenSolver, iterative, not computeDirect): x3 = the eigenvector most
//      aligned with N_π (largest |x·N_π|). The seed's text says "smallest inner product",
//      but only the most aligned one makes x3 the object's up axis, which the rest of its
//      method (x_π1, x_π2 in the table plane from x1, x2) needs. x1 = the remaining one
//      with the larger eigenvalue, x2 the other. Signs: x3·N_π >= 0, x1·(-μ̄) >= 0 (toward
//      the camera side), x2 = x3 × x1 (right-handed: x1 × x2 = x3).
//    - eigenvalues = the variances of Ō along x1, x2, x3.
//    - p_π = μ̄ - (N_π·μ̄ + d) N_π (the origin of F_o projected onto π).
//    - x_πi = N_π × (x_i × N_π) / |.| (i = 1, 2), each signed so that x_πi·(-p_π) >= 0.
//    - Eq. (2): c = the in-plane unit direction from p_π toward the camera (the origin):
//      -p_π minus its N_π component, normalised (0 when the camera is straight above p_π).
//      w = x_π1 if x_π1·c >= x_π2·c else x_π2, "whichever points closer to the direction
//      of the RGB camera"; w' = N_π × w.
//    - extent_m = (max - min of x1·p, max - min of x2·p, max of h(p)) over Ō.
//    - valid = |Ō| >= min_points; an invalid row has zeros everywhere except `inliers`,
//      which holds |Ō| (0 for an empty region).
// The numpy twins are camproj.reference.cloud (same steps, same order of the float
// arithmetic of 1-3, so that their maps and labels equal these exactly).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "camproj/image.hpp"

namespace camproj::cloud {

using camproj::RowMajorD;
using camproj::RowMajorF;
using camproj::RowMajorI32;
using camproj::RowMajorU8;
using PointsF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;
using VectorI64 = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>;
using VectorB = Eigen::Matrix<bool, Eigen::Dynamic, 1>;

/// Views over caller buffers (no copies).
using camproj::ConstFMap;
using camproj::ConstI32Map;
using camproj::ConstU8Map;
using camproj::DMap;
using camproj::FMap;
using camproj::I32Map;
using ConstPointsMap = Eigen::Map<const PointsF>;
using PointsMap = Eigen::Map<PointsF>;
using ConstI64Map = Eigen::Map<const VectorI64>;
using I64Map = Eigen::Map<VectorI64>;
using BMap = Eigen::Map<VectorB>;

/// Largest |‖N_π‖ - 1| accepted for the plane normal.
inline constexpr double kUnitTolerance = 1e-6;
/// T_w_table must agree with the plane: z axis · N_π >= this, |h(origin)| <= kOnPlaneM.
inline constexpr double kAxisCosTolerance = 0.999;
inline constexpr double kOnPlaneM = 0.01;
/// Relative and absolute (m²) ridge added to the covariance of the Mahalanobis step.
inline constexpr double kRidgeRel = 1e-6;
inline constexpr double kRidgeAbs = 1e-12;
/// Largest histogram_bins accepted.
inline constexpr int kMaxHistogramBins = 1 << 20;

/// Keyword arguments of preprocess_disparity.
struct PreprocessParams {
  double table_margin_m = 0.01;  ///< table rule: h <= margin is table, finite
  double max_height_m = 0.35;    ///< workspace box height, > table_margin_m
  double workspace_x_lo = -0.30, workspace_x_hi = 0.30;  ///< table-frame x range, lo < hi
  double workspace_y_lo = -0.22, workspace_y_hi = 0.22;  ///< table-frame y range, lo < hi
  int histogram_bins = 128;                              ///< 1..kMaxHistogramBins
};

/// What rule (a) found (for diagnostics and tests).
struct BackgroundCut {
  bool applied = false;          ///< the peak bin lies beyond the workspace: pixels <= edge cut
  int peak_bin = -1;             ///< -1 when the table-removed map has no nonzero pixel
  double peak_upper_edge = 0.0;  ///< e, 1/m
  double workspace_min_disparity = 0.0;  ///< dmin = 1 / Zmax, 1/m (+inf when Zmax <= 0)
};

/// Step 1. depth_m: H x W metres. Writes the three H x W maps (they must not overlap
/// depth_m or each other). Throws std::invalid_argument on an empty or mismatched map, a
/// non-pinhole K, a non-unit or non-finite plane normal, d <= 0 (camera under the table),
/// a non-rigid T_w_table or one that disagrees with the plane, or bad parameters.
BackgroundCut preprocess_disparity(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                                   const Eigen::Vector4d& plane, const Eigen::Matrix4d& T_w_table,
                                   const PreprocessParams& params, FMap disparity_raw,
                                   FMap disparity_table_removed, FMap disparity_background_removed);

/// Step 2. saliency_mask: h x w (0 / nonzero), disparity: H x W with H = k h, W = k w,
/// labels: H x W output. Returns n. Throws std::invalid_argument on mismatched shapes or
/// min_area_px < 0.
int segment_regions(const ConstU8Map& saliency_mask, const ConstFMap& disparity, int min_area_px,
                    I32Map labels);

/// The labelled points of step 3 in raster order (x, y, z per point) with their labels,
/// between its two halves: the first `count` entries (the vectors keep their capacity
/// between calls).
struct RegionScan {
  std::vector<float> xyz;
  std::vector<std::int32_t> label;
  Eigen::Index count = 0;
};

/// Step 3, first half: offsets (n + 1) of the points of labels 1..n with a valid depth,
/// and their points in raster order. Throws std::invalid_argument on mismatched shapes,
/// n < 0, a label outside [0, n] or a bad K.
void scan_region_points(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                        const ConstI32Map& labels, int n, I64Map offsets, RegionScan& scan);

/// Step 3, second half: writes points (offsets[n] x 3), grouped by label as the offsets
/// say, raster order within a label (a stable counting sort of the scan).
void fill_region_points(const ConstI64Map& offsets, const RegionScan& scan, PointsMap points);

/// Keyword arguments of object_frames.
struct FrameParams {
  double mahalanobis_T = 2.5;  ///< T, finite, > 0
  int min_points = 30;         ///< >= 1
};

/// Outputs of object_frames, n rows each (caller buffers): n x 3 double maps, axes n x 9
/// (row-major 3 x 3 per region, columns x1, x2, x3), inliers n, valid n.
struct ObjectFramesOut {
  DMap mean, axes, eigenvalues, p_pi, x_pi1, x_pi2, w, w_prime, extent_m;
  I64Map inliers;
  BMap valid;
};

/// Step 4. points: N x 3 camera-frame points; offsets: n + 1 non-decreasing values in
/// [0, N], region i = points[offsets[i-1]:offsets[i]]. Throws std::invalid_argument on bad
/// offsets, a bad plane, bad parameters or a non-finite point in a region.
void object_frames(const ConstPointsMap& points, const ConstI64Map& offsets,
                   const Eigen::Vector4d& plane, const FrameParams& params, ObjectFramesOut& out);

}  // namespace camproj::cloud
