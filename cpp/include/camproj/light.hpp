// Projector-light compositing: adds the light a DLP projector throws on the scene to a
// camera image rendered under room light, with shadows.
//
// The projector is modelled as the dual of a pinhole camera, seed §2.1 (projector as the
// dual of a pinhole camera, "projecting out"): a ray leaves the projector centre through
// projector pixel (up, vp) of the bitmap it displays, seed §3.4 (bitmap displayed by the
// projector), and lights the first surface it meets. The kernel works backwards from each
// camera pixel: back-project it to a 3D point, project that point into the projector
// ("projecting out" read in reverse) to find which bitmap texel lights it, test it against
// a depth map rendered from the projector (shadow map) and add the irradiance the
// projector delivers there.
//
// Conventions: row-major images, pixel (u, v) centred at image coordinate (u, v)
// (OpenCV), optical frames x right, y down, z forward; K = [[fx,0,cx],[0,fy,cy],[0,0,1]].
// T_p_c is the pose of the camera frame in the projector frame: p_p = T_p_c * p_c.
//
// The math, per camera pixel (u, v) with a valid depth z (finite and > 0):
//  1. X = z * ((u - cx) / fx, (v - cy) / fy, 1) in the camera frame.
//  2. Normal from the back-projected neighbours. Horizontally: du = X(u+1) - X(u-1) when
//     both neighbours are valid and within the depth-jump threshold
//     (|z_nb - z| <= kDepthJumpRel * z), else the one-sided difference with the one valid,
//     non-jumping neighbour (X(u+1) - X or X - X(u-1)), else none. Vertically the same
//     gives dv. n = normalize(du x dv), flipped so that n . X <= 0 (it faces the camera).
//     If du or dv is missing, or du x dv is zero or not finite, n = -X / |X|.
//  3. Xp = T_p_c * X. If Xp.z <= 1e-6 the pixel gets no projector light.
//  4. (up, vp) = K_proj projection of Xp. Outside [-0.5, Wp - 0.5] x [-0.5, Hp - 0.5]
//     the pixel gets no projector light. Otherwise the emitted light e is sampled
//     bilinearly, clamped to the edge texels, per channel (a grey bitmap feeds all three
//     channels). The 2.2 gamma is applied per texel BEFORE interpolation (light mixes
//     linearly): e(b) = black_level + (1 - black_level) * (b / 255)^2.2, via a 256-entry
//     table; then e = (1-fy) * ((1-fx) e00 + fx e01) + fy * ((1-fx) e10 + fx e11) with
//     x0 = floor(up), fx = up - x0 (likewise y) and indices clamped to the bitmap.
//  5. Shadow test, percentage-closer filtering: (us, vs) = K_shadow projection of Xp,
//     nearest texel (iu, iv) = (floor(us + 0.5), floor(vs + 0.5)). Over the 3x3 texels
//     around it that lie inside the shadow map, a texel is lit when it holds no occluder
//     (its depth d is 0, negative or not finite) or Xp.z <= d + (shadow_bias_m +
//     shadow_bias_rel * Xp.z). lit = lit texels / texels inside (1 when none is inside).
//  6. Projector centre in the camera frame c = -R^T t (T_p_c = [R t; 0 1]); r = |c - X|,
//     l = (c - X) / r, cos = max(0, n . l) (a NaN counts as 0).
//  7. E_ch = g * e_ch with g = projector_irradiance * cos / r^2 * lit: the irradiance,
//     written to irradiance_out (linear units, 1 = a white surface at full exposure).
//  8. Colour: lin(v) = (v / 255)^2.2 (256-entry table), out_lin = room_gain * lin(room_ch)
//     + lin(albedo_ch) * E_ch, out = encode(out_lin). encode clips to [0, 1] (a
//     saturating camera, it never wraps) and indexes a 4096-entry table at
//     idx = int(out_lin * 4095 + 0.5) holding floor(255 * (idx / 4095)^(1/2.2) + 0.5).
// Pixels with an invalid depth: E = 0 and out = encode(room_gain * lin(room)).
//
// Arithmetic: geometry, sampling and colour in float (IEEE, evaluated in the order
// written here); the tables are computed in double and stored as float / uint8. The numpy
// twin camproj.reference.light.composite_projector follows the same steps and order.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

#include "camproj/image.hpp"

namespace camproj::light {

/// Relative depth jump above which a neighbour is not used for the normal (step 2).
inline constexpr float kDepthJumpRel = 0.05f;
/// Minimum projector-frame depth of a lit point, metres (step 3).
inline constexpr float kMinProjectorDepth = 1e-6f;
/// Gamma of the 8-bit encoding of room, albedo and bitmap images.
inline constexpr double kGamma = 2.2;
/// Entries of the linear -> 8-bit encoding table (step 8).
inline constexpr int kEncodeLutSize = 4096;

using camproj::RowMajorF;
using camproj::RowMajorU8;
/// Read-only views over caller buffers (no copies). Colour images are H x (3W) maps of
/// interleaved RGB rows; a bitmap is Hp x (channels * Wp).
using camproj::ConstFMap;
using camproj::ConstU8Map;
using camproj::FMap;
using camproj::U8Map;

/// Scalar parameters of composite_projector (the Python keyword arguments).
struct CompositeParams {
  double room_gain = 1.0;             ///< scale of the room-light image, >= 0
  double projector_irradiance = 1.6;  ///< irradiance of a white texel at 1 m, normal incidence
  double black_level = 0.002;         ///< light a black texel still emits, in [0, 1]
  double shadow_bias_m = 0.004;       ///< absolute shadow-map bias, metres
  double shadow_bias_rel = 0.005;     ///< shadow-map bias relative to the projector depth
};

/// The 256-entry decoding table lin(v) = (v / 255)^2.2 (step 8).
std::array<float, 256> linear_lut();
/// The 256-entry emission table e(b) = black + (1 - black) (b / 255)^2.2 (step 4).
std::array<float, 256> emission_lut(double black_level);
/// The 4096-entry encoding table floor(255 (i / 4095)^(1/2.2) + 0.5) (step 8).
std::array<std::uint8_t, kEncodeLutSize> encode_lut();

/// Composites the projector light onto one camera frame (steps 1-8 above).
///
/// room, albedo: H x 3W (RGB uint8, gamma 2.2); depth_m: H x W metres along the camera
/// axis (0 or non-finite = no surface); K_cam: camera intrinsics; T_p_c: camera pose in the
/// projector frame (rigid); shadow_depth_m: Hs x Ws projector-frame z-depth rendered with
/// K_shadow (0 = nothing there); bitmap: Hp x (bitmap_channels * Wp), bitmap_channels 1 or
/// 3, shown with K_proj. Writes out (H x 3W uint8) and irradiance_out (H x 3W float).
/// out may be the same buffer as room or albedo (each pixel reads its inputs before it is
/// written); irradiance_out must not overlap any input.
/// Throws std::invalid_argument on inconsistent shapes, a non-pinhole or non-finite K, a
/// non-rigid T_p_c, an empty bitmap or shadow map, or out-of-range parameters.
void composite_projector(const ConstU8Map& room, const ConstU8Map& albedo, const ConstFMap& depth_m,
                         const Eigen::Matrix3d& K_cam, const Eigen::Matrix4d& T_p_c,
                         const ConstFMap& shadow_depth_m, const Eigen::Matrix3d& K_shadow,
                         const ConstU8Map& bitmap, int bitmap_channels,
                         const Eigen::Matrix3d& K_proj, const CompositeParams& params, U8Map out,
                         FMap irradiance_out);

}  // namespace camproj::light
