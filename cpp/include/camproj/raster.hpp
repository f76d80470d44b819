// Pattern kernels of the feedback projection: designed vertices carried into the projector,
// and the projector's bitmap of white segments on black.
//
// Seed §3.4 ("Projecting feedback patterns on the table"): each designed vertex M_ci of a
// pattern, in the Kinect (world) frame, is mapped into the projector frame by the calibrated
// pose, M_pi = [R_p T_p; 0 1] M_ci, normalised, m_pi = M_pi / Z_pi, and taken to projector
// pixels by the projector's intrinsics; then "a bitmap is generated with a black background
// and white line segments with the desired end points". Here the segments are anti-aliased
// capsules of a given width.
//
// Conventions: row-major bitmaps, pixel (u, v) centred at image coordinate (u, v) (u = column,
// v = row); projector optical frame x right, y down, z forward;
// K_p = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] (s = skew, usually 0).
//
// 1. project_to_projector, per point X (double arithmetic, in this order):
//      x = ((R00 X0 + R01 X1) + R02 X2) + t0, y and z likewise     (M_pi = [R_p T_p; 0 1] M_ci)
//      u = (fx x) / z + (s y) / z + cx,  v = (fy y) / z + cy        (m_pi = M_pi / Z_pi, then K_p)
//    and (NaN, NaN) where z <= 1e-9 or z is NaN (at or behind the projector's centre).
// 2. draw_segments, per segment (p0, p1) = ((u0, v0), (u1, v1)) of full width w, skipped when
//    an endpoint or w is not finite:
//      r = max(w, 0) / 2 + 0.5, d = p1 - p0, L2 = d0 d0 + d1 d1
//      for the pixels (u, v) of the bounding box [floor(min u - r), ceil(max u + r)] x
//      [floor(min v - r), ceil(max v + r)] clipped to the bitmap:
//        t = clip(((u - u0) d0 + (v - v0) d1) / L2, 0, 1)   (t = 0 when L2 == 0)
//        dist = sqrt(du du + dv dv), du = u - (u0 + t d0), dv = v - (v0 + t d1)
//        coverage = clip(r - dist, 0, 1)        (a capsule with a one-pixel linear ramp)
//        bitmap(v, u) = max(bitmap(v, u), floor(255 coverage + 0.5))
//    Segments are drawn in order; a pixel keeps the largest value any segment gives it, so
//    the result does not depend on the order and drawing twice changes nothing.
//    Only the pixels whose coverage can be > 0 are visited: per row of the bounding box, the
//    span where the row meets the capsule of radius r (the union of the two end discs and
//    the band 0 <= t <= 1, |distance to the line| <= r), widened by one pixel each side so
//    that rounding never drops a pixel. Pixels left out have a true distance > r, so their
//    computed coverage is < 1/510 and their value 0, whenever the rounding error of dist is
//    below 1/510 px, i.e. for coordinates and radii up to kSpanLimit (beyond it, every
//    pixel of the clipped bounding box is visited).
//    Within a span, the run where the row meets the capsule of radius r - 1.001 (the core)
//    is set to 255 without the per-pixel formula: there the computed r - dist is at least
//    1.001 less rounding, > 1, so the formula clips the coverage to 1 and gives 255 too (for radii
//    up to 1e4 px; wider strokes take the formula everywhere). A NaN coverage (only from
//    overflowing coordinates, |p| ~ 1e154 or more) gives 0, as the twin's cast does on x86-64.
// The numpy twins are camproj.reference.raster: draw_segments performs the same IEEE double
// operations in the same order per pixel, so the bitmaps are bit-identical (L2 aside: the
// twin takes it as d @ d, which an FMA-using BLAS rounds once instead of twice; that 1-ulp
// difference could change a value only at an exact rounding tie, never seen in the tests).
// project_to_projector agrees with its twin to rounding (the twin's P @ R.T goes through
// BLAS, which may fuse the multiply-adds).
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "camproj/image.hpp"

namespace camproj::raster {

using PointsD = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using PixelsD = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
/// One segment per row: u0, v0, u1, v1 (the (M, 2, 2) array of the binding).
using SegmentsD = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;
using VectorD = Eigen::Matrix<double, Eigen::Dynamic, 1>;
using camproj::RowMajorU8;

/// Views over caller buffers (no copies).
using ConstPointsMap = Eigen::Map<const PointsD>;
using PixelsMap = Eigen::Map<PixelsD>;
using ConstSegmentsMap = Eigen::Map<const SegmentsD>;
using ConstVectorDMap = Eigen::Map<const VectorD>;
using camproj::U8Map;

/// Points with z <= this (in the projector frame) project to NaN.
inline constexpr double kMinDepth = 1e-9;
/// Largest |T_p_w(3, j) - [0, 0, 0, 1]_j| accepted.
inline constexpr double kLastRowTolerance = 1e-9;
/// Coordinates and radii (px) up to which a row's span is computed; beyond, whole rows of
/// the clipped bounding box are visited.
inline constexpr double kSpanLimit = 1e6;

/// Step 1. points_w: N x 3 Kinect-frame points (any values; non-finite ones give NaN or
/// inf); T_p_w: the projector pose, p_p = T_p_w p_w (finite, last row [0, 0, 0, 1]);
/// K_p: [[fx, s, cx], [0, fy, cy], [0, 0, 1]], finite, fx > 0, fy > 0. Writes N x 2 pixels
/// (u, v) into `pixels` (which must not overlap points_w). Throws std::invalid_argument on
/// mismatched sizes, a bad T_p_w or a bad K_p.
void project_to_projector(const ConstPointsMap& points_w, const Eigen::Matrix4d& T_p_w,
                          const Eigen::Matrix3d& K_p, PixelsMap pixels);

/// Step 2. Draws M segments (rows of segments_px: u0, v0, u1, v1 in pixels) of full widths
/// widths_px (M) into `bitmap` (H x W, in place; either may be 0). Non-finite segments or
/// widths are skipped, a negative width draws as 0 (a one-pixel ramp around the segment).
/// Throws std::invalid_argument when widths_px does not have M entries.
void draw_segments(U8Map bitmap, const ConstSegmentsMap& segments_px,
                   const ConstVectorDMap& widths_px);

}  // namespace camproj::raster
