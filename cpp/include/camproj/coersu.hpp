// COERSU's perception kernels (seed 002, Jafari and Jarvis): the region-edge segmentation
// whose nine parameters the genetic tuner sets (§3.1), the edge-mismatch error of its
// fitness (§3.1, Eq. 1) and the region moments of recognition and orientation (§3.2,
// Eqs. 2-5; §3.6, Eq. 7).
//
// segment (rgb H x W x 3, the nine SegmentParams) -> labels H x W (0 = background,
// 1..n objects) and their edge image. At the working resolution h = H / zoom,
// w = W / zoom (floors):
//  1. zoom-out (the seed's "averaging (zoom out)" pre-processing): I(y, x, c) =
//     float(sum of the zoom x zoom block's uint8 values) / float(zoom * zoom).
//  2. Gaussian pre-smoothing, sigma_px (0: none): taps k_i = exp(-i^2 / (2 sigma^2)),
//     |i| <= ceil(3 sigma), normalised in double, then float; a horizontal then a vertical
//     pass, borders replicated, acc = 0, acc += k_i * I(x + i) for i = -r..r (float).
//  3. colour gradient: per channel the 3 x 3 Sobel derivatives (borders replicated),
//     gx = (I(y-1,x+1) + 2 I(y,x+1) + I(y+1,x+1)) - (I(y-1,x-1) + 2 I(y,x-1) + I(y+1,x-1)),
//     gy likewise down minus up; g2 = sum over c of gx^2 then gy^2 (float, in that order).
//  4. edges by hysteresis (Canny's double threshold without the thinning): a pixel is
//     strong when g2 > float(edge_high^2), weak when g2 > float(edge_low^2) (edge_low is
//     clamped to edge_high); the edge pixels E are the weak pixels 8-connected through weak
//     pixels to a strong one. A step of D grey levels in one channel gives g = 4 D.
//  5. region growing: two 4-neighbours p, q that are both outside E join when
//     max_c |I(p, c) - I(q, c)| <= float(color_tol); the regions are the components.
//  6. background: the reference colour b is the per-channel lower median (element
//     (n - 1) / 2 of the sorted values) of the working image's outermost ring of pixels
//     (the table fills the view's border). A region of at least min_area_px pixels is
//     background when |mean - b| (Euclidean RGB, double) <= bg_tol and its mean colour's
//     saturation (max - min) / max < sat_gate; otherwise it is an object seed. Regions of
//     fewer than min_area_px pixels and the edge pixels are undecided.
//  7. edge absorption: grow_px times, an undecided pixel with an object-seed 8-neighbour
//     joins the objects (a geodesic dilation into the undecided pixels): the edge band
//     around an object and its small inner regions (highlights) go to it.
//  8. the objects are the components of that mask, 8-connected through one more absorption
//     step (pieces of one object that a band of up to two undecided pixels still parts,
//     e.g. a knife's dark handle and its steel blade, are one object; the extra step's
//     pixels stay background), with at least min_area_px object pixels, numbered 1..n in
//     the raster order of their first object pixel; others are 0.
// Labels go back to H x W by nearest neighbour (pixel (y, x) takes working pixel
// (min(y / zoom, h - 1), min(x / zoom, w - 1))); edges = label_edges(labels).
//
// label_edges: pixel p is an edge (1) when one of its 4-neighbours has another label
// (the boundary pixels on both sides of every label change, object to background too).
//
// edge_mismatch (Eq. 1's error_i): with D_T (resp. D_P) the truth (resp. prediction)
// dilated by a (2 tol_px + 1) square, error = #(P and not D_T) + #(T and not D_P): predicted
// edge pixels farther than tol_px (Chebyshev) from any true edge pixel, plus true edge
// pixels farther than tol_px from any predicted one. tol_px = 0 is the plain count of
// mismatching pixels (#(P xor T)).
//
// region_moments (Eqs. 2-5, 7) per label l = 1..n, f = [labels == l], x the column and y
// the row (OpenCV's cv::moments convention), double: m00, m10, m01 (Eq. 5), the central
// moments mu20, mu11, mu02 summed directly over (x - xbar)^p (y - ybar)^q (Eq. 4),
// nu_pq = mu_pq / m00^((p + q + 2) / 2), A = nu20 + nu02 (Eq. 2, Hu's phi1),
// B = (nu20 - nu02)^2 + 4 nu11^2 (Eq. 3, Hu's phi2), theta = 0.5 atan2(2 mu11, mu20 - mu02)
// (Eq. 7, radians, image axes x right, y down), the perimeter (crack length: pixel sides
// between the region and anything else, the image border included), the area (= m00) and
// the mean R, G, B over the region's pixels. Empty labels give zeros.
// The numpy twin is camproj.reference.coersu (same arithmetic: equal labels and errors,
// moments to 1e-12 relative).
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "camproj/image.hpp"

namespace camproj::coersu {

using camproj::ConstI32Map;
using camproj::ConstU8Map;
using camproj::DMap;
using camproj::I32Map;
using camproj::U8Map;

/// The nine tuned parameters of the region-edge segmentation (seed §3.1).
struct SegmentParams {
  int zoom = 1;             ///< 1. zoom-out factor (block averaging), 1..8
  double sigma_px = 1.0;    ///< 2. Gaussian pre-smoothing, working pixels, 0..10 (0: none)
  double edge_low = 20.0;   ///< 3. hysteresis low threshold on the Sobel magnitude, >= 0
  double edge_high = 60.0;  ///< 4. hysteresis high threshold on the Sobel magnitude, >= 0
  double color_tol = 8.0;   ///< 5. region growing: largest channel step, grey levels, >= 0
  int min_area_px = 40;     ///< 6. smallest region / object, working pixels, >= 1
  double bg_tol = 30.0;     ///< 7. background: colour distance to the border median, >= 0
  double sat_gate = 1.0;    ///< 8. background only below this saturation, 0..1 (1: no gate)
  int grow_px = 1;          ///< 9. edge absorption steps, working pixels, 0..32
};

/// Columns of region_moments' output.
inline constexpr int kMomentColumns = 17;

/// rgb: H x 3W (interleaved); labels, edges: H x W. Returns n, the number of objects.
/// Throws std::invalid_argument on bad shapes or parameters (naming the parameter) or an
/// image smaller than zoom x zoom.
int segment(const ConstU8Map& rgb, const SegmentParams& params, I32Map labels, U8Map edges);

/// Edge image (0/1) of a label image: label changes between 4-neighbours, both sides.
void label_edges(const ConstI32Map& labels, U8Map edges);

/// Eq. 1's error_i: edge pixels of one image without a counterpart in the other within
/// tol_px (Chebyshev), summed both ways. Non-zero pixels are edges. Throws on a shape
/// mismatch or tol_px < 0.
long long edge_mismatch(const ConstU8Map& edges, const ConstU8Map& truth, int tol_px);

/// Per label 1..n one row of kMomentColumns doubles (see above) into out (n x 17).
/// rgb (H x 3W) gives the mean colour. Throws on bad shapes or labels outside [0, n].
void region_moments(const ConstI32Map& labels, int n, const ConstU8Map& rgb, DMap out);

}  // namespace camproj::coersu
