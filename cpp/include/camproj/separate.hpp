// Separation of touching objects: splits each salient region of segment_regions into the
// objects it holds, by where its points stand on the table (an extension of seed §3.3-3.4,
// between the regions of Fig. 3 f and the object frames of §3.4).
//
// The seed takes each thresholded-saliency region as one object; two objects that touch or
// hide one another in the image then come out as one region (its open problem: 82.4 % with
// occlusion against 90.5 % without, Table I). Objects standing on a table are apart on the
// table even where they overlap in the image: dropped onto the table plane, the points of
// each fall on that object's footprint, and footprints do not overlap. The kernel clusters
// each region's points on a top-down occupancy grid of the table plane — the 2-D form of
// Euclidean cluster extraction on a voxel grid (Rusu, "Semantic 3D Object Maps for
// Everyday Manipulation in Human Living Environments", PhD thesis, TU München 2009, its
// Euclidean clustering; PCL's EuclideanClusterExtraction), with the table plane as the
// seed's π (§3.2) and the grid's 8-connected components as the clusters.
//
// separate_regions, per labelled pixel (u, v) with label l in 1..n and a valid depth z
// (raster order):
//   X = z * (f(a_u), f(b_v), 1) (float, as region_points), a_u = (u - cx) / fx,
//   b_v = (v - cy) / fy, each rounded to float once;
//   the in-plane basis e1 = N_π × r / |N_π × r|, r = (1, 0, 0) if |nx| < 0.9 else
//   (0, 1, 0), e2 = N_π × e1 (double);
//   s = X0 e1_0 + X1 e1_1 + X2 e1_2, t likewise with e2 (double, that order);
//   cell (i, j) = (floor(s / cell_m), floor(t / cell_m)).
// Per region, a cell is occupied when it holds at least min_cell_points of the region's
// points; the occupied cells' 8-connected components (cv::connectedComponents on the
// region's bounding grid) are its clusters. Bridge splitting (min_core_cells > 0): two
// objects whose footprints come within a cell of each other at one corner join through a
// thin bridge of cells; the grid eroded by a 3 x 3 square (outside = empty) loses the
// bridge, and each of its 8-connected components of at least min_core_cells cells is a
// core. A cluster holding two or more cores is split: each of its cells goes to the core
// of its nearest core cell (squared cell distance, ties: the first core cell in raster
// order of the grid) — one erosion step of marker-based watershed splitting of touching
// blobs (Vincent and Soille, IEEE PAMI 13(6), 1991), with a Voronoi assignment to the
// markers in place of the flooding. A cluster with fewer cores (thin objects that erode
// away whole) stays as it is. A pixel takes its cell's cluster (none when
// its cell is not occupied). Clusters with fewer than min_points pixels are dropped (too
// small to be an object: noise, flying pixels, slivers); the others, over all regions, are
// numbered 1..m in the raster order of their first pixel (segment_regions' rule). Pixels
// of no kept cluster, and labelled pixels without a valid depth, get 0.
//
// Merging (merge_height_m >= 0): a nearer object can cut the visible part of a farther
// one in two (a box seen on both sides of a cup in front of it); its pieces are apart on
// the table only because the space between them is hidden. Two kept clusters A, B (of
// any input regions: the nearer object may cut the region too), with top heights (the largest h of
// their points) within merge_height_m of each other, are tested along the segment joining the
// centres of their closest pair of cells (ca, cb, squared cell distance D², the first pair in the
// (A cells sorted by (i, j), B cells likewise) order on ties): K = max(ceil(D) - 1, 1)
// samples (one where the closest cells touch: no gap on the grid, yet the point between
// them may lie behind a third object, a thin object cut in two by one in front) at
// ca + 0.5 + (cb - ca) k / (K + 1), k = 1..K (cell units, times cell_m), each at the
// heights htop * {1, 2, 3} / 4, htop = the smaller top. Each sample X (camera frame:
// s e1 + t e2 + (h - d) N_π) is projected to the pixel (floor(fx X0 / X2 + cx + 0.5),
// floor(fy X1 / X2 + cy + 0.5)); it is *free* when that pixel's depth exceeds X2 +
// depth_margin_m (the camera sees past it: empty space), *hidden* when the depth is below
// X2 - depth_margin_m and the pixel belongs to a kept cluster other than A and B (a
// third, nearer object covers it). A and B merge when at least half of all 3K samples
// are hidden and at most an eighth free (a few samples at the pieces' own edges see past
// them) (free-space reasoning as in occupancy mapping: a
// gap the camera cannot see into does not separate two pieces of one object; a gap it
// sees through does). Merges are transitive (union-find); the merged labels are
// numbered again by first pixel. The two pieces of an occluding pair are not merged: the
// gap between them is hidden by one of them, not by a third object.
// The numpy twin is camproj.reference.separate (same arithmetic, equal labels).
#pragma once

#include <Eigen/Core>

#include "camproj/image.hpp"

namespace camproj::separate {

using camproj::ConstFMap;
using camproj::ConstI32Map;
using camproj::I32Map;

/// Keyword arguments of separate_regions.
struct SeparateParams {
  double cell_m = 0.008;          ///< grid cell side on the table plane, metres, finite, > 0
  int min_cell_points = 1;        ///< points that make a cell occupied, >= 1
  int min_core_cells = 6;         ///< bridge splitting: smallest core, cells; 0: no splitting
  int min_points = 150;           ///< smallest kept cluster, pixels, >= 0
  double merge_height_m = 0.015;  ///< merge: largest top-height difference; < 0: no merging
  double depth_margin_m = 0.015;  ///< merge: depth tolerance of the free / hidden tests, >= 0
};

/// Largest bounding grid (cells) of one region.
inline constexpr long long kMaxGridCells = 1LL << 24;

/// depth_m, labels, out: H x W (out must not overlap labels); labels in [0, n]; plane as in
/// camproj/cloud.hpp. Returns m, the number of labels of out. Throws std::invalid_argument
/// on mismatched shapes, n < 0, a label outside [0, n], a bad K or plane, bad parameters,
/// or a region spanning more than kMaxGridCells cells.
int separate_regions(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                     const Eigen::Vector4d& plane, const ConstI32Map& labels, int n,
                     const SeparateParams& params, I32Map out);

}  // namespace camproj::separate
