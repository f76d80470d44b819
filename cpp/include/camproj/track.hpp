// Feature kernels of the visual-servoing loop: the four points of the projected arrow and
// their frame-to-frame tracking.
//
// Seed §4.3 (the arrow recovered as the difference of the image with the pattern and the
// image just before it is projected; the segments ab, ac, ad detected by the Hough
// transform; the three meet at the vertex a) and §5.3 (the four points tracked by KLT).
//
// Conventions: row-major images, pixel (x, y) centred at image coordinate (x, y), x right,
// y down. All arithmetic in double.
//
// 1. arrow_features(diff) on the absolute grey difference image:
//    - mask: the pixels with diff >= threshold, in raster order.
//    - Hough: theta_k = k pi / theta_bins, rho = x cos theta_k + y sin theta_k, its bin
//      (int)(rho + 0.5 + D) (> 0: the floor), D = ceil(hypot(W, H)); one vote per mask pixel per
//      theta.
//    - up to 3 segments, strongest first (at most 3 + 6 peaks are examined): the peak is the
//      first maximum of the accumulator in (theta, rho) raster order; it is rejected when its
//      votes < min_votes, which ends the search. The line is refined twice by total least
//      squares over the live mask pixels within `band` of it (centroid, principal
//      direction angle 0.5 atan2(2 Sxy, Sxx - Syy)). Along it, t = dir . (p - centroid) in
//      bins floor(t - t_min); the segment is the longest run of occupied bins with gaps of at
//      most max_gap empty bins (the first on ties). Its pixels (in band, in the run) are
//      removed from the accumulator; a run shorter than min_length is discarded so.
//    - fewer than 3 segments -> ok False. Vertex a: least-squares intersection of the three
//      lines (normal equations sum n n^T a = sum n rho); ok False when the smallest
//      eigenvalue of sum n n^T is below 0.05 (near-parallel lines) or a lies farther than
//      3 band from a line.
//    - refinement: every mask pixel within band of the segment [a, e_i] (e_i the end of
//      segment i's run farther from a) of its nearest such segment is assigned to it; pixels
//      closer to a than r_ex = min(band / sin(phi_min / 2), 0.4 min_i |e_i - a|) (phi_min the
//      smallest angle between two of the segments) are left out, where the strokes overlap.
//      Each line is refit (TLS) on its pixels and a is intersected again.
//    - ends: u_i the unit direction of line i pointing from a to e_i; over segment i's
//      pixels (reassigned to the refined lines) with |perp| <= 1, t_ext = max (p - a) . u_i;
//      the stroke width w_i = (pixels with t in [t_ext / 4, 3 t_ext / 4]) / (t_ext / 2) (mask
//      pixels per unit length); the end is a + (t_ext - w_i / 2) u_i (the mask's capsule cap
//      reaches w_i / 2 beyond the stroke's end).
//    - labels: the shaft is the segment i maximising u_i . unit(u_j + u_k) (its direction
//      bisects the other two); b is its end. c is the head end with (b - a) x (c - a) < 0 in
//      image coordinates, d the one with > 0 (x the 2-D cross product bx cy - by cx). This is
//      design.arrow_segments' c (the +30 degrees, +w' side) for every camera above the table:
//      with image x ~ w', y ~ w (camera z = x X y = w' X w = -N_pi, into the table) the map
//      from (w, w') to the image reverses orientation, so c's cross product is negative.
//    - segments = [[a, b], [a, c], [a, d]] as design.arrow_segments orders them.
// 2. klt_track(prev, next, points): pyramidal Lucas-Kanade after Bouguet.
//    - pyramids: level 0 = the image; level l+1 = pyrDown(level l): 5x5 binomial
//      [1 4 6 4 1]^T [1 4 6 4 1] / 256, BORDER_REFLECT_101, rounded (sum + 128) >> 8 to uint8,
//      size ((W + 1) / 2, (H + 1) / 2) (OpenCV's cv::pyrDown's values). `levels` is the top
//      level (OpenCV's maxLevel): levels + 1 images. Levels >= 1 are computed lazily, in
//      bands of 8 full rows, only where the samples (and the bands above them) read; each
//      pixel is the whole-image pyrDown's value (the integer 5x5 sum is exact, the borders
//      reflect on the whole level). Buffers are kept per thread between calls.
//    - sampling: bilinear, coordinates clamped to the level's pixel range (replicated
//      border). Gradients: central differences of the bilinearly sampled prev patch.
//    - per point, from the top level down with guess g (0 at the top): P = p / 2^l; A, Ix,
//      Iy on the (2h+1)^2 window at P (h = window / 2); G = sum [Ix^2 IxIy; IxIy Iy^2]; lost
//      when lambda_min(G) / (2h+1)^2 < min_eigen. v = 0; each iteration: Q = P + g + v, lost
//      when Q leaves [0, W_l - 1] x [0, H_l - 1]; B the next window at Q; eta = G^-1 sum
//      (A - B) (Ix, Iy); v += eta; stop when |eta| < epsilon. Then Q = P + g + v is checked
//      again, g = 2 (g + v) for the next level. Result p + g + v at level 0; error = mean
//      |A - B| there (NaN for a lost point, whose output point is the last estimate).
//    - a non-finite point, or one farther than 2^levels (max(W, H) + window + 4) px from
//      the origin, is lost as given (the second: its top-level window reads only border,
//      det G = 0, so it would be lost there anyway); iterations in [1, 1000].
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>

namespace camproj::track {

struct ArrowParams {
  int threshold = 40;
  double band = 3.0;
  int min_votes = 30;
  double min_length = 15.0;
  int max_gap = 3;
  int theta_bins = 180;
};

struct ArrowFeatures {
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero(),
                  c = Eigen::Vector2d::Zero(), d = Eigen::Vector2d::Zero();
  bool ok = false;
  std::string reason;
};

/// The arrow's four points from the (H, W) difference image; see the header comment.
/// Throws std::invalid_argument for bad parameters; a failed detection is ok = false.
ArrowFeatures arrow_features(const std::uint8_t* diff, int H, int W, const ArrowParams& p);

struct KltParams {
  int window = 21;
  int levels = 3;
  int iterations = 20;
  double epsilon = 0.01;
  double min_eigen = 1e-2;
};

/// Tracks n points (x, y) from prev to next (both (H, W) uint8); writes out (n, 2),
/// status (n) and error (n). Throws std::invalid_argument for bad parameters.
void klt_track(const std::uint8_t* prev, const std::uint8_t* next, int H, int W,
               const double* points, int n, const KltParams& p, double* out, bool* status,
               double* error);

}  // namespace camproj::track
