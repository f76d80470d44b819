// Projector-light compositing; the math is documented step by step in camproj/light.hpp.
// Seed §2.1 (projector as the dual of a pinhole camera), §3.4 (bitmap displayed by the
// projector).
//
// Layout of the work, row by row: stage A computes the geometry of every pixel of the row
// (back-projection, normal, projector / shadow-map coordinates, cos / r^2), four pixels at
// a time with SSE2 where available; stage B then visits the pixels that can be lit for the
// shadow test, the bitmap sampling and the colour, and writes the unlit ones from a table.
#include "camproj/light.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "simd.hpp"

namespace camproj::light {

namespace {

constexpr float kFloatMax = std::numeric_limits<float>::max();

void fail(const std::string& msg) { throw std::invalid_argument(msg); }

/// floor(x) as an int for |x| < 2^31 (callers bound x first).
inline int floor_to_int(float x) {
  const int i = static_cast<int>(x);
  return i - (x < static_cast<float>(i) ? 1 : 0);
}

/// Linear value -> 8-bit code: clip to [0, 1] (NaN -> 1), then the 4096-entry table.
inline std::uint8_t encode(float x, const std::uint8_t* enc) {
  int idx;
  if (!(x < 1.f)) {
    idx = kEncodeLutSize - 1;
  } else if (!(x > 0.f)) {
    idx = 0;
  } else {
    idx = static_cast<int>(x * static_cast<float>(kEncodeLutSize - 1) + 0.5f);
  }
  return enc[idx];
}

/// 1 when shadow-map depth d holds an occluder of a point at projector depth zp (step 5):
/// d is a real depth (finite, > 0) and zp > d + q, q the bias.
inline int occluded(float d, float zp, float q) {
  return static_cast<int>(d > 0.f) & static_cast<int>(d <= kFloatMax) &
         static_cast<int>(zp > d + q);
}

struct Pinhole {
  double fx, fy, cx, cy;
};

Pinhole check_pinhole(const Eigen::Matrix3d& K, const char* name) {
  if (!K.allFinite()) fail(std::string(name) + ": must be finite");
  if (K(0, 1) != 0.0 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    fail(std::string(name) + ": must be a pinhole matrix [[fx,0,cx],[0,fy,cy],[0,0,1]]");
  }
  if (!(K(0, 0) > 0.0 && K(1, 1) > 0.0)) fail(std::string(name) + ": fx and fy must be > 0");
  return {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
}

void check_rigid(const Eigen::Matrix4d& T) {
  if (!T.allFinite()) fail("T_p_c: must be finite");
  if (T(3, 0) != 0.0 || T(3, 1) != 0.0 || T(3, 2) != 0.0 || T(3, 3) != 1.0) {
    fail("T_p_c: last row must be [0, 0, 0, 1]");
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(err <= 1e-5) || !(R.determinant() > 0.0)) {
    fail("T_p_c: rotation block must be orthonormal with determinant +1 (a rigid transform)");
  }
}

void check_params(const CompositeParams& p) {
  // finite in float, the precision the kernel works in
  if (!(p.room_gain >= 0.0 && p.room_gain <= kFloatMax)) {
    fail("room_gain: must be finite (as a float32) and >= 0");
  }
  if (!(p.projector_irradiance >= 0.0 && p.projector_irradiance <= kFloatMax)) {
    fail("projector_irradiance: must be finite (as a float32) and >= 0");
  }
  if (!(p.black_level >= 0.0 && p.black_level <= 1.0)) fail("black_level: must be in [0, 1]");
  if (!std::isfinite(p.shadow_bias_m)) fail("shadow_bias_m: must be finite");
  if (!std::isfinite(p.shadow_bias_rel)) fail("shadow_bias_rel: must be finite");
}

/// Byte ranges [a, a + na) and [b, b + nb) intersect.
bool overlap(const void* a, std::size_t na, const void* b, std::size_t nb) {
  if (na == 0 || nb == 0) return false;
  const auto pa = reinterpret_cast<std::uintptr_t>(a);
  const auto pb = reinterpret_cast<std::uintptr_t>(b);
  return pa < pb + nb && pb < pa + na;
}

template <typename M>
std::size_t nbytes(const M& m) {
  return static_cast<std::size_t>(m.size()) * sizeof(typename M::Scalar);
}

// ---- lanes: the per-pixel geometry (stage A) is written once, as a template over a lane
// type: `float` (one pixel) or, with SSE2, `F4` (four pixels). Every lane operation is a
// single IEEE operation (add, mul, div, sqrt, compare, select), so both give bit-identical
// results, and so does the numpy twin, which evaluates the same expressions elementwise.

using namespace camproj::simd;  // lanes (simd.hpp): float / F4, bool / M4

/// Per-call constants of stage A, as floats.
struct Geometry {
  float r00, r01, r02, r10, r11, r12, r20, r21, r22;  // R of T_p_c
  float t0, t1, t2;                                   // t of T_p_c
  float c0, c1, c2;                                   // projector centre, camera frame
  float fxp, fyp, cxp, cyp, up_max, vp_max;           // K_proj, bitmap bounds
  float fxs, fys, cxs, cys;                           // K_shadow
  float power;                                        // projector_irradiance
};

/// Stage A outputs of one row: g0 = projector_irradiance * cos / r^2 where the pixel can be
/// lit (valid depth, Xp.z > 1e-6, inside the bitmap, cos > 0), else 0; the projector and
/// shadow-map coordinates and the projector-frame depth.
struct RowOut {
  float* g0;
  float* up;
  float* vp;
  float* us;
  float* vs;
  float* zp;
};

/// Stage A for one lane of pixels: steps 1, 2, 3, 4 (coordinates), 6 and 7 (without the
/// shadow term). z: depth; zl, zr, zu, zd: its left, right, upper, lower neighbours (0 off
/// the image); a, al, ar: (u - cx) / fx at u, u - 1, u + 1; b, bu, bd: (v - cy) / fy at
/// v, v - 1, v + 1.
template <class F>
inline void stage_a(const Geometry& k, F z, F zl, F zr, F zu, F zd, F a, F al, F ar, F b, F bu,
                    F bd, const RowOut& o, Eigen::Index u) {
  const F zero(0.f), one(1.f), fmax(kFloatMax);
  // 1. back-projection
  const F X = z * a, Y = z * b, Z = z;
  // 3. projector frame
  const F xp = F(k.r00) * X + F(k.r01) * Y + F(k.r02) * Z + F(k.t0);
  const F yp = F(k.r10) * X + F(k.r11) * Y + F(k.r12) * Z + F(k.t1);
  const F zp = F(k.r20) * X + F(k.r21) * Y + F(k.r22) * Z + F(k.t2);
  // 4. projector pixel ("projecting out", seed §2.1) and shadow-map pixel
  const F iz = one / zp;
  const F xn = xp * iz, yn = yp * iz;
  const F up = F(k.fxp) * xn + F(k.cxp), vp = F(k.fyp) * yn + F(k.cyp);
  const F us = F(k.fxs) * xn + F(k.cxs), vs = F(k.fys) * yn + F(k.cys);
  auto cand = mand(mand(z > zero, z <= fmax), zp > F(kMinProjectorDepth));
  cand = mand(
      cand, mand(mand(up >= F(-0.5f), up <= F(k.up_max)), mand(vp >= F(-0.5f), vp <= F(k.vp_max))));
  if (!any(cand)) {  // no pixel of this lane reaches the bitmap: skip steps 2, 6, 7
    store(o.g0 + u, zero);
    return;
  }
  // 2. normal from the back-projected neighbours
  const F jump = F(kDepthJumpRel) * z;
  const auto okl = mand(mand(zl > zero, zl <= fmax), vabs(zl - z) <= jump);
  const auto okr = mand(mand(zr > zero, zr <= fmax), vabs(zr - z) <= jump);
  const auto oku = mand(mand(zu > zero, zu <= fmax), vabs(zu - z) <= jump);
  const auto okd = mand(mand(zd > zero, zd <= fmax), vabs(zd - z) <= jump);
  const F Xl = zl * al, Yl = zl * b, Xr = zr * ar, Yr = zr * b;
  const F Xu = zu * a, Yu = zu * bu, Xd = zd * a, Yd = zd * bd;
  const auto both_u = mand(okl, okr), both_v = mand(oku, okd);
  const F dux = sel(both_u, Xr - Xl, sel(okr, Xr - X, X - Xl));
  const F duy = sel(both_u, Yr - Yl, sel(okr, Yr - Y, Y - Yl));
  const F duz = sel(both_u, zr - zl, sel(okr, zr - Z, Z - zl));
  const F dvx = sel(both_v, Xd - Xu, sel(okd, Xd - X, X - Xu));
  const F dvy = sel(both_v, Yd - Yu, sel(okd, Yd - Y, Y - Yu));
  const F dvz = sel(both_v, zd - zu, sel(okd, zd - Z, Z - zu));
  const F cx = duy * dvz - duz * dvy;
  const F cy = duz * dvx - dux * dvz;
  const F cz = dux * dvy - duy * dvx;
  const F cc = cx * cx + cy * cy + cz * cz;
  const auto use = mand(mand(mor(okl, okr), mor(oku, okd)), mand(cc > zero, cc <= fmax));
  const auto flip = cx * X + cy * Y + cz * Z > zero;
  F nx = sel(use, sel(flip, -cx, cx), -X);
  F ny = sel(use, sel(flip, -cy, cy), -Y);
  F nz = sel(use, sel(flip, -cz, cz), -Z);
  const F inv_n = one / vsqrt(nx * nx + ny * ny + nz * nz);
  nx = nx * inv_n;
  ny = ny * inv_n;
  nz = nz * inv_n;
  // 6. incidence and distance to the projector centre
  const F lx = F(k.c0) - X, ly = F(k.c1) - Y, lz = F(k.c2) - Z;
  const F r2 = lx * lx + ly * ly + lz * lz;
  const F r = vsqrt(r2);
  const F cosi = (nx * lx + ny * ly + nz * lz) / r;
  cand = mand(cand, cosi > zero);
  // 7. irradiance without the shadow term
  const F g0 = F(k.power) * cosi / r2;
  store(o.g0 + u, sel(cand, g0, zero));
  store(o.up + u, up);
  store(o.vp + u, vp);
  store(o.us + u, us);
  store(o.vs + u, vs);
  store(o.zp + u, zp);
}

/// Number of occluders among the three shadow-map texels p[0..2] (step 5).
inline int occluders3(const float* p, float zp, float q) {
#if CAMPROJ_SSE2
  const __m128 lo = _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(p));
  const __m128 d = _mm_movelh_ps(lo, _mm_load_ss(p + 2));  // (p0, p1, p2, 0)
  const __m128 m = _mm_and_ps(
      _mm_and_ps(_mm_cmpgt_ps(d, _mm_setzero_ps()), _mm_cmple_ps(d, _mm_set1_ps(kFloatMax))),
      _mm_cmpgt_ps(_mm_set1_ps(zp), _mm_add_ps(d, _mm_set1_ps(q))));
  static constexpr int kBits[8] = {0, 1, 1, 2, 1, 2, 2, 3};
  return kBits[_mm_movemask_ps(m) & 7];
#else
  return occluded(p[0], zp, q) + occluded(p[1], zp, q) + occluded(p[2], zp, q);
#endif
}

}  // namespace

std::array<float, 256> linear_lut() {
  std::array<float, 256> lut{};
  for (int i = 0; i < 256; ++i) lut[i] = static_cast<float>(std::pow(i / 255.0, kGamma));
  return lut;
}

std::array<float, 256> emission_lut(double black_level) {
  std::array<float, 256> lut{};
  for (int i = 0; i < 256; ++i) {
    lut[i] = static_cast<float>(black_level + (1.0 - black_level) * std::pow(i / 255.0, kGamma));
  }
  return lut;
}

std::array<std::uint8_t, kEncodeLutSize> encode_lut() {
  std::array<std::uint8_t, kEncodeLutSize> lut{};
  for (int i = 0; i < kEncodeLutSize; ++i) {
    const double y = 255.0 * std::pow(i / static_cast<double>(kEncodeLutSize - 1), 1.0 / kGamma);
    lut[i] = static_cast<std::uint8_t>(std::floor(y + 0.5));
  }
  return lut;
}

void composite_projector(const ConstU8Map& room, const ConstU8Map& albedo, const ConstFMap& depth_m,
                         const Eigen::Matrix3d& K_cam, const Eigen::Matrix4d& T_p_c,
                         const ConstFMap& shadow_depth_m, const Eigen::Matrix3d& K_shadow,
                         const ConstU8Map& bitmap, int bitmap_channels,
                         const Eigen::Matrix3d& K_proj, const CompositeParams& params, U8Map out,
                         FMap irradiance_out) {
  // ---- validation: everything the loop relies on for in-bounds access ----
  const Eigen::Index H = depth_m.rows();
  const Eigen::Index W = depth_m.cols();
  if (room.rows() != H || room.cols() != 3 * W) fail("room: must be (H, W, 3) like depth_m");
  if (albedo.rows() != H || albedo.cols() != 3 * W) fail("albedo: must have room's shape");
  if (out.rows() != H || out.cols() != 3 * W) fail("out: must have room's shape");
  if (irradiance_out.rows() != H || irradiance_out.cols() != 3 * W) {
    fail("irradiance_out: must have room's shape");
  }
  if (bitmap_channels != 1 && bitmap_channels != 3) fail("bitmap: must have 1 or 3 channels");
  if (bitmap.rows() < 1 || bitmap.cols() < bitmap_channels ||
      bitmap.cols() % bitmap_channels != 0) {
    fail("bitmap: must be a non-empty (Hp, Wp) or (Hp, Wp, 3) image");
  }
  if (shadow_depth_m.rows() < 1 || shadow_depth_m.cols() < 1) {
    fail("shadow_depth_m: must be a non-empty (Hs, Ws) image");
  }
  constexpr Eigen::Index kMaxSide = std::numeric_limits<int>::max() / 8;  // int texel indices
  if (bitmap.rows() > kMaxSide || bitmap.cols() > kMaxSide || shadow_depth_m.rows() > kMaxSide ||
      shadow_depth_m.cols() > kMaxSide) {
    fail("bitmap / shadow_depth_m: too large");
  }
  const Pinhole kc = check_pinhole(K_cam, "K_cam");
  const Pinhole ks = check_pinhole(K_shadow, "K_shadow");
  const Pinhole kp = check_pinhole(K_proj, "K_proj");
  check_rigid(T_p_c);
  check_params(params);
  const void* irr = irradiance_out.data();
  const std::size_t nirr = nbytes(irradiance_out);
  if (overlap(irr, nirr, room.data(), nbytes(room)) ||
      overlap(irr, nirr, albedo.data(), nbytes(albedo)) ||
      overlap(irr, nirr, depth_m.data(), nbytes(depth_m)) ||
      overlap(irr, nirr, shadow_depth_m.data(), nbytes(shadow_depth_m)) ||
      overlap(irr, nirr, bitmap.data(), nbytes(bitmap)) ||
      overlap(irr, nirr, out.data(), nbytes(out))) {
    fail("irradiance_out: must not share memory with an input or with out");
  }
  const std::size_t nout = nbytes(out);
  if ((out.data() != room.data() && overlap(out.data(), nout, room.data(), nbytes(room))) ||
      (out.data() != albedo.data() && overlap(out.data(), nout, albedo.data(), nbytes(albedo))) ||
      overlap(out.data(), nout, depth_m.data(), nbytes(depth_m)) ||
      overlap(out.data(), nout, shadow_depth_m.data(), nbytes(shadow_depth_m)) ||
      overlap(out.data(), nout, bitmap.data(), nbytes(bitmap))) {
    fail("out: must be room, albedo, or a buffer that shares no memory with the inputs");
  }
  if (H == 0 || W == 0) return;

  // ---- per-call precomputation ----
  const std::array<float, 256> lin = linear_lut();
  const std::array<float, 256> emit = emission_lut(params.black_level);
  const std::array<std::uint8_t, kEncodeLutSize> enc = encode_lut();
  const std::uint8_t* encp = enc.data();
  const float gain = static_cast<float>(params.room_gain);
  // Pixels without projector light: out = encode(room_gain * lin(room) + lin(albedo) * 0),
  // which is the same number as encode(room_gain * lin(room)): one table.
  std::array<std::uint8_t, 256> room_only{};
  for (int i = 0; i < 256; ++i) room_only[i] = encode(gain * lin[i], encp);
  // lit_fraction[n][k] = k / n, the PCF result for k lit texels of n inside (step 5).
  float lit_fraction[10][10] = {};
  for (int n = 1; n <= 9; ++n) {
    for (int k = 0; k <= n; ++k) lit_fraction[n][k] = static_cast<float>(k) / static_cast<float>(n);
  }

  // Per-column and per-row back-projection terms (u - cx) / fx and (v - cy) / fy.
  std::vector<float> ax(static_cast<std::size_t>(W));
  std::vector<float> by(static_cast<std::size_t>(H));
  for (Eigen::Index u = 0; u < W; ++u) {
    ax[u] = static_cast<float>((static_cast<double>(u) - kc.cx) / kc.fx);
  }
  for (Eigen::Index v = 0; v < H; ++v) {
    by[v] = static_cast<float>((static_cast<double>(v) - kc.cy) / kc.fy);
  }

  const Eigen::Matrix3d Rd = T_p_c.topLeftCorner<3, 3>();
  const Eigen::Vector3d td = T_p_c.topRightCorner<3, 1>();
  const Eigen::Vector3d cd = -Rd.transpose() * td;  // projector centre, camera frame
  const int Hp = static_cast<int>(bitmap.rows());
  const int Wp = static_cast<int>(bitmap.cols() / bitmap_channels);
  const int Hs = static_cast<int>(shadow_depth_m.rows());
  const int Ws = static_cast<int>(shadow_depth_m.cols());
  auto f = [](double x) { return static_cast<float>(x); };
  const Geometry geo{f(Rd(0, 0)), f(Rd(0, 1)),
                     f(Rd(0, 2)), f(Rd(1, 0)),
                     f(Rd(1, 1)), f(Rd(1, 2)),
                     f(Rd(2, 0)), f(Rd(2, 1)),
                     f(Rd(2, 2)), f(td(0)),
                     f(td(1)),    f(td(2)),
                     f(cd(0)),    f(cd(1)),
                     f(cd(2)),    f(kp.fx),
                     f(kp.fy),    f(kp.cx),
                     f(kp.cy),    f(Wp - 0.5),
                     f(Hp - 0.5), f(ks.fx),
                     f(ks.fy),    f(ks.cx),
                     f(ks.cy),    f(params.projector_irradiance)};
  // Bound on the shadow-map coordinate before it is converted to int.
  const float us_lo = -4.f, us_hi = static_cast<float>(Ws) + 4.f;
  const float vs_lo = -4.f, vs_hi = static_cast<float>(Hs) + 4.f;
  const float bias_m = f(params.shadow_bias_m);
  const float bias_rel = f(params.shadow_bias_rel);
  const std::uint8_t* bmp = bitmap.data();
  const float* sdm = shadow_depth_m.data();
  const bool grey = bitmap_channels == 1;

  // Row buffers of stage A, and a row of zeros for the neighbours above / below the image.
  const std::size_t Wz = static_cast<std::size_t>(W);
  std::vector<float> rowbuf(6 * Wz);
  const RowOut ro{rowbuf.data(),          rowbuf.data() + Wz,     rowbuf.data() + 2 * Wz,
                  rowbuf.data() + 3 * Wz, rowbuf.data() + 4 * Wz, rowbuf.data() + 5 * Wz};
  std::vector<float> zeros(Wz, 0.f);

  for (Eigen::Index v = 0; v < H; ++v) {
    const float* zc = depth_m.data() + v * W;
    const float* zu = v > 0 ? zc - W : zeros.data();
    const float* zd = v + 1 < H ? zc + W : zeros.data();
    const float b = by[v];
    const float bu = v > 0 ? by[v - 1] : 0.f;
    const float bd = v + 1 < H ? by[v + 1] : 0.f;

    // ---- stage A: geometry of the whole row (vectorised where SSE2 is available) ----
    auto scalar_a = [&](Eigen::Index u) {
      const float zl = u > 0 ? zc[u - 1] : 0.f, al = u > 0 ? ax[u - 1] : 0.f;
      const float zr = u + 1 < W ? zc[u + 1] : 0.f, ar = u + 1 < W ? ax[u + 1] : 0.f;
      stage_a<float>(geo, zc[u], zl, zr, zu[u], zd[u], ax[u], al, ar, b, bu, bd, ro, u);
    };
    Eigen::Index u = 0;
    scalar_a(u++);
#if CAMPROJ_SSE2
    {
      const F4 b4(b), bu4(bu), bd4(bd);
      for (; u + 5 <= W; u += 4) {  // lanes u..u+3 read columns u-1..u+4, all inside
        stage_a<F4>(geo, load(zc + u), load(zc + u - 1), load(zc + u + 1), load(zu + u),
                    load(zd + u), load(ax.data() + u), load(ax.data() + u - 1),
                    load(ax.data() + u + 1), b4, bu4, bd4, ro, u);
      }
    }
#endif
    for (; u < W; ++u) scalar_a(u);

    // ---- stage B: shadow test, bitmap sampling and colour, pixel by pixel ----
    const std::uint8_t* rm = room.data() + v * 3 * W;
    const std::uint8_t* al = albedo.data() + v * 3 * W;
    std::uint8_t* po = out.data() + v * 3 * W;
    float* pe = irradiance_out.data() + v * 3 * W;
    for (u = 0; u < W; ++u, rm += 3, al += 3, po += 3, pe += 3) {
      float g = ro.g0[u];
      if (g > 0.f) {
        // 5. shadow test, 3x3 percentage-closer filtering
        const float us = ro.us[u], vs = ro.vs[u], zp = ro.zp[u];
        float lit = 1.f;
        if (us > us_lo && us < us_hi && vs > vs_lo && vs < vs_hi) {
          const int iu = floor_to_int(us + 0.5f), iv = floor_to_int(vs + 0.5f);
          const float q = bias_m + bias_rel * zp;
          if (iu >= 1 && iu <= Ws - 2 && iv >= 1 && iv <= Hs - 2) {
            const float* s0 = sdm + static_cast<std::ptrdiff_t>(iv - 1) * Ws + (iu - 1);
            const int n_occ =
                occluders3(s0, zp, q) + occluders3(s0 + Ws, zp, q) + occluders3(s0 + 2 * Ws, zp, q);
            lit = lit_fraction[9][9 - n_occ];
          } else {
            const int su0 = std::max(iu - 1, 0), su1 = std::min(iu + 1, Ws - 1);
            const int sv0 = std::max(iv - 1, 0), sv1 = std::min(iv + 1, Hs - 1);
            if (su0 <= su1 && sv0 <= sv1) {
              int n_occ = 0;
              for (int sv = sv0; sv <= sv1; ++sv) {
                const float* srow = sdm + static_cast<std::ptrdiff_t>(sv) * Ws;
                for (int su = su0; su <= su1; ++su) n_occ += occluded(srow[su], zp, q);
              }
              const int n_in = (su1 - su0 + 1) * (sv1 - sv0 + 1);
              lit = lit_fraction[n_in][n_in - n_occ];
            }
          }
        }
        g = g * lit;  // 7. E = projector_irradiance * cos / r^2 * lit * e
      }
      if (!(g > 0.f)) {
        pe[0] = pe[1] = pe[2] = 0.f;
        po[0] = room_only[rm[0]];
        po[1] = room_only[rm[1]];
        po[2] = room_only[rm[2]];
        continue;
      }
      // 4. bilinear emission, gamma applied per texel (bitmap of seed §3.4)
      const float up = ro.up[u], vp = ro.vp[u];
      const int x0 = floor_to_int(up), y0 = floor_to_int(vp);
      const float fx = up - static_cast<float>(x0), fy = vp - static_cast<float>(y0);
      const float gx = 1.f - fx, gy = 1.f - fy;
      const int xa = std::max(x0, 0), xb = std::min(x0 + 1, Wp - 1);
      const int ya = std::max(y0, 0), yb = std::min(y0 + 1, Hp - 1);
      float e[3];
      if (grey) {
        const std::uint8_t* ra = bmp + static_cast<std::ptrdiff_t>(ya) * Wp;
        const std::uint8_t* rb = bmp + static_cast<std::ptrdiff_t>(yb) * Wp;
        e[0] = gy * (gx * emit[ra[xa]] + fx * emit[ra[xb]]) +
               fy * (gx * emit[rb[xa]] + fx * emit[rb[xb]]);
        e[1] = e[2] = e[0];
      } else {
        const std::uint8_t* ra = bmp + static_cast<std::ptrdiff_t>(ya) * Wp * 3;
        const std::uint8_t* rb = bmp + static_cast<std::ptrdiff_t>(yb) * Wp * 3;
        for (int ch = 0; ch < 3; ++ch) {
          e[ch] = gy * (gx * emit[ra[3 * xa + ch]] + fx * emit[ra[3 * xb + ch]]) +
                  fy * (gx * emit[rb[3 * xa + ch]] + fx * emit[rb[3 * xb + ch]]);
        }
      }
      // 7. irradiance; 8. colour
      for (int ch = 0; ch < 3; ++ch) {
        const float E = g * e[ch];
        const float lin_out = gain * lin[rm[ch]] + lin[al[ch]] * E;
        pe[ch] = E;
        po[ch] = encode(lin_out, encp);
      }
    }
  }
}

}  // namespace camproj::light
