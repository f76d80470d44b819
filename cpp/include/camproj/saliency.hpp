// Saliency of an RGB image with its pre-processed disparity: the Itti-Koch-Niebur model
// (L. Itti, C. Koch, E. Niebur, "A model of saliency-based visual attention for rapid scene
// analysis", IEEE PAMI 20(11), 1998) with the disparity map as a fourth feature, seed §3.3
// (disparity as a saliency feature), and the feature maps weighted as in seed §2.2
// (information-theoretic feature map weighting, p(M), W(M) = −log p(M), S = Σ W M).
//
// Inputs: rgb H x W x 3 uint8 (RGB order); disparity H x W float, the pre-processed
// disparity of seed Fig. 3(d) (table and background removed upstream: nonzero on the objects
// only, any positive scale). H and W are multiples of 4 and >= 64. Outputs at level 2 of the
// pyramid, h x w = H/4 x W/4 (160 x 120 for 640 x 480).
//
// The math, step by step (sizes for 640 x 480 in brackets):
//  1. Level-0 features, with s = r8 + g8 + b8 (an integer): intensity I = float(s) * c765,
//     c765 = float(1 / 765) (I = (r + g + b) / 3 with r = r8 / 255, ..., up to rounding).
//     Colour, where 10 s >= max(s) and s > 0 (I >= 0.1 max I; Itti: hue is not perceived at
//     low luminance): inv = 3 / float(s), r = r8 inv, g = g8 inv, b = b8 inv (r8 / 255
//     normalised by I), else r = g = b = 0. Itti's broadly tuned channels
//     R = r - (g + b) 0.5, G = g - (r + b) 0.5, B = b - (r + g) 0.5,
//     Y = ((r + g) 0.5 - |r - g| 0.5) - b, negatives set to 0.
//     Disparity: a value d is valid when FLT_MIN <= d <= 1e30 (NaN, inf, negatives, zero,
//     denormals and absurdly large values count as 0; the cap keeps the sums finite).
//     D = d * float(1 / dmax), dmax = the largest valid d as a float (D = 0 everywhere when
//     nothing is valid): the disparity's units are arbitrary, and on I's [0, 1] scale the
//     feature-map floor of step 5 means the same for D as for I. (A power-of-two rescaling
//     of the input gives the same bits; any other changes only the rounding.)
//  2. Gaussian pyramid, levels 0..8 [640x480, 320x240, ..., 5x4, 3x2]: the 5-tap binomial
//     [1 4 6 4 1] / 16 with decimation and border reflect-101, as cv2.pyrDown (output size
//     ((w + 1) / 2, (h + 1) / 2)); the horizontal pass first, then the vertical one, each
//     ((a0 + a4) + (a1 + a3) * 4) + a2 * 6, and the result times 1 / 256. Pyramids of I, R,
//     G, B, Y and D to level 8.
//  3. Per level l in 2..8: RG = R - G, BY = B - Y; orientation O_theta = |Gabor_theta * I_l|
//     for theta = 0, 45, 90, 135 degrees: 9 x 9 kernels, isotropic Gaussian envelope sigma =
//     2 px, wavelength lambda = 4 px, phase 0 (the real, even part), made exactly zero-mean
//     by removing the Gaussian-weighted DC; theta is the direction of the wave vector in
//     image axes (x right, y down). With g the envelope normalised to sum 1, k = 2 pi /
//     lambda, a = k / sqrt(2), gc = g cos(a x), gs = g sin(a x):
//     K0 = g(y) h0(x), h0 = g (cos(k x) - kappa0), kappa0 = sum g cos(k x); K90 = h0(y) g(x);
//     K45 = gc gc^T - gs gs^T - kappa45 g g^T; K135 = gc gc^T + gs gs^T - kappa45 g g^T,
//     kappa45 = (sum gc)^2 - (sum gs)^2. All are separable sums, evaluated as 9-tap
//     horizontal passes then 9-tap vertical passes (taps accumulated in order, border
//     reflect-101): O45 = |(C - S) - kappa45 G|, O135 = |(C + S) - kappa45 G| with C, S, G
//     the gc-gc, gs-gs, g-g responses. The levels are coarse: 9 taps at level 2 span 36
//     input pixels.
//  4. Centre-surround, (c, s) = (2,5) (2,6) (3,6) (3,7) (4,7) (4,8). up() is bilinear
//     resizing with cv2.resize INTER_LINEAR half-pixel centres: source coordinate
//     f = float((d + 0.5) * n_src / n_dst - 0.5), i0 = floor(f), w1 = f - i0, w0 = 1 - w1;
//     outside [0, n_src - 1) the sample is clamped to the edge pixel with weights (1, 0);
//     horizontal pass first: t = S[i0] w0 + S[i1] w1, then vertical the same way. Feature
//     maps: |I_c - up(I_s)| (6); colour |RG_c - up(RG_s)| and |BY_c - up(BY_s)| (12), the
//     centre-surround difference of each opponency as Itti's own code computes it (the
//     paper's |(R-G)(c) - (G-R)(s)| reads as a sum, which lights up any uniformly
//     coloured surface, a beige table included); orientation |O_c - up(O_s)| (24);
//     disparity |D_c - up(D_s)| (6), as the intensity.
//  5. Each feature map is brought to level 2 (up() when c > 2), normalised by N(., 1e-4)
//     and summed, channel by channel (I; RG then BY; 0, 45, 90, 135 degrees; D) and pair by
//     pair in the order above, into the conspicuity maps of intensity, colour, orientation
//     and disparity, each then scaled to [0, 1] (seed 2.2: normalisation "to convert all
//     feature maps to the same scale"; the IT weights of step 6 decide how much each
//     counts: Itti's N(.) there would suppress a map with several objects of similar
//     strength). The disparity is not used as D_2 itself: pre-processed, it is object-only
//     (zero but on the objects), so nearly all of its mass lies above tau max, p(M) ~ 1 and
//     W = -ln p(M) ~ 0 (0.05 on synthetic_table_scene, against 0.9 to 2.6 for the other
//     maps): depth would hardly count, against seed 3.3's intent (isolate the objects out
//     of the table plane). Its centre-surround maps have the structure of the other
//     features' maps, so the weights of step 6 compare like with like (W 0.90 there).
//     N(M, floor), Itti's map normalisation (normalize_map below): with m = max M, a map with
//     m <= floor is all zeros (floor 1e-4 for the feature maps, whose values are on the
//     [0, 1] scale of I and D: it keeps rounding noise of uniform images from being blown
//     up).
//     A local maximum is a pixel v > 0.05 m that is > its 8-neighbours before it in raster
//     order (up-left, up, up-right, left) and >= those after it; neighbours outside the map
//     do not count. A plateau of equal values thus gives one local maximum, and the first
//     pixel equal to m always is one. mbar = mean of v / m (float quotients, summed in
//     double: exact, since v / m > 0.05 is a multiple of 2^-28) over the local maxima other
//     than that global one (0 without any). N(M) = M * float((1 - mbar)^2 / m): M scaled to
//     [0, 1] times (1 - mbar)^2.
//  6. Weights, seed §2.2 (feature_weight below): p(M) = sum M_tau / sum M with M_tau = M where
//     M > float(tau) max M (else 0), sums in double; W(M) = -ln p(M); W = 0 for a map with
//     sum M = 0 (and for p = 1). S = ((W0 M0 + W1 M1) + W2 M2) + W3 M3, divided by max S when
//     that is > 0 (an image with nothing salient gives S = 0).
//
// Where this departs from Itti 1998, as specified for this project: the colour maps use the
// paper's literal |(R - G)(c) - (G - R)(s)| (the iNVT code uses |RG(c) - RG(s)|); the 24
// orientation maps are summed into one conspicuity map normalised once (Itti normalises per
// orientation first); N(.) excludes the global maximum from mbar and multiplies by
// (1 - mbar)^2 on the [0, 1] scale.
//
// Arithmetic: float, evaluated in the order written here (the core library is compiled
// with -ffp-contract=off: no FMA contraction); the Gabor factors are computed in double and stored
// as float. The numpy twin camproj.reference.saliency follows the same steps and order and
// reproduces the maps bit for bit (the p(M) sums aside, whose order differs: the weights agree to
// float rounding). The C++ evaluates its own loops rather than cv::pyrDown / cv::filter2D /
// cv::resize: OpenCV's SIMD and scalar paths associate the sums differently (and dispatch to FMA on
// AVX2 builds), which would let N's local-maximum tests flip between the two implementations. Its
// row kernels exist for the baseline ISA (SSE2 on x86-64) and for AVX2 (without FMA), chosen once
// at run time; both give the same bits. CAMPROJ_SALIENCY_ISA=baseline in the environment forces the
// baseline kernels. One thread; a per-thread workspace is reused.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "camproj/image.hpp"

namespace camproj::saliency {

/// Pyramid levels 0..8.
inline constexpr int kLevels = 9;
/// The level of the output maps, (H / 4, W / 4).
inline constexpr int kOutputLevel = 2;
/// Minimum image height and width (multiples of 4).
inline constexpr int kMinSize = 64;
/// Number of conspicuity maps: intensity, colour, orientation, disparity.
inline constexpr int kFeatures = 4;
/// Gabor kernels: radius (9 x 9), envelope sigma and wavelength in pixels of the level.
inline constexpr int kGaborRadius = 4;
inline constexpr double kGaborSigma = 2.0;
inline constexpr double kGaborLambda = 4.0;
/// A local maximum of N(.) must exceed this fraction of the map's maximum.
inline constexpr float kLocalMaxFraction = 0.05f;
/// N(.) of a feature map whose maximum is <= this gives zeros (step 5).
inline constexpr float kFeatureFloor = 1e-4f;
/// Valid disparities are in [FLT_MIN, kMaxDisparity] (step 1; keeps the pyramid finite).
inline constexpr float kMaxDisparity = 1e30f;
/// Colour channels are computed where I >= max(I) / kColourLumaDivisor (step 1).
inline constexpr int kColourLumaDivisor = 10;

using camproj::RowMajorF;
using camproj::RowMajorU8;
/// Views over caller buffers (no copies). rgb is an H x (3W) map of interleaved RGB rows.
using camproj::ConstFMap;
using camproj::ConstU8Map;
using camproj::FMap;

/// The saliency model, steps 1-6 above, for one frame.
///
/// rgb: H x 3W (RGB uint8); disparity: H x W (pre-processed, object-only, any positive
/// scale); weight_tau: the threshold tau of p(M), in [0, 1). Writes saliency_out (H/4 x W/4,
/// in [0, 1]), conspicuity_out (4 H/4 x W/4: the maps of intensity, colour, orientation and
/// disparity stacked vertically) and weights_out (W(M) of the four maps). Outputs must not
/// overlap the inputs. Reuses a per-thread workspace (no allocation once warm). Throws
/// std::invalid_argument on sizes that are not multiples of 4 or below 64, inconsistent
/// shapes or a weight_tau outside [0, 1).
void saliency(const ConstU8Map& rgb, const ConstFMap& disparity, double weight_tau,
              FMap saliency_out, FMap conspicuity_out, std::array<float, kFeatures>& weights_out);

/// N(M, floor) of step 5 on an h x w map, written to out (may be m itself). Throws
/// std::invalid_argument on inconsistent shapes, a negative or non-finite value or floor.
void normalize_map(const ConstFMap& m, float floor, FMap out);

/// W(M) of step 6 for one map (seed §2.2). Throws std::invalid_argument on a negative or
/// non-finite value or a tau outside [0, 1).
float feature_weight(const ConstFMap& m, double tau);

}  // namespace camproj::saliency
