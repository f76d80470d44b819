// Saliency model (Itti et al. 1998 + the disparity feature of seed §3.3 + the weighting of
// seed §2.2); the math is documented step by step in camproj/saliency.hpp.
//
// Layout of the work: level 0 is never stored; its rows are turned into features and
// filtered horizontally on the fly into a five-row ring, from which the level-1 rows are
// filtered vertically. Levels 1..8, the Gabor responses and the level-2 feature maps live in
// a per-thread workspace that is reused from call to call. N(.) collects its local-maximum
// candidates while a level-2 feature map is being written, row by row.
//
// Every float expression is evaluated in the order the header (and the numpy twin) writes
// it. The row kernels exist twice, for the baseline ISA (SSE2 on x86-64) and, chosen once at
// run time, for AVX2 (without FMA): the same IEEE operations on 4 or 8 lanes, so both give
// the same bits. CAMPROJ_SALIENCY_ISA=baseline in the environment forces the baseline ones.

// No fused multiply-add contraction: the numpy twin rounds every product.
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#include "camproj/saliency.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <stdexcept>
#include <string>
#include <vector>

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CAMPROJ_SALIENCY_SSE2 1
#else
#define CAMPROJ_SALIENCY_SSE2 0
#endif

#if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__))
#include <immintrin.h>
#define CAMPROJ_SALIENCY_AVX2 1
#define CAMPROJ_AVX2_TARGET __attribute__((target("avx2")))
#define CAMPROJ_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define CAMPROJ_SALIENCY_AVX2 0
#define CAMPROJ_ALWAYS_INLINE inline
#endif

namespace camproj::saliency {

namespace {

constexpr int kLevel0Maps = 6;    // I, R, G, B, Y and the disparity D
constexpr int kDisparityMap = 5;  // the index of D among them
constexpr int kTaps = 2 * kGaborRadius + 1;
constexpr int kOrientations = 4;
constexpr int kPairs = 6;
constexpr int kPairC[kPairs] = {2, 2, 3, 3, 4, 4};
constexpr int kPairS[kPairs] = {5, 6, 6, 7, 7, 8};
constexpr float kInv765 = static_cast<float>(1.0 / 765.0);  // I = s * kInv765 (step 1)

void fail(const std::string& msg) { throw std::invalid_argument(msg); }

/// OpenCV's BORDER_REFLECT_101 for any index and any length n >= 1.
inline int reflect101(int i, int n) {
  if (n == 1) return 0;
  const int period = 2 * n - 2;
  i %= period;
  if (i < 0) i += period;
  return i >= n ? period - i : i;
}

// ------------------------------------------------------------------------------ scalar math

inline float vmax(float a, float b) { return a > b ? a : b; }
inline float vabs(float a) { return std::fabs(a); }
inline bool mand(bool a, bool b) { return a && b; }
inline float keep(bool m, float a) { return m ? a : 0.f; }

#if CAMPROJ_SALIENCY_SSE2
// Four lanes with SSE2: every operation is the IEEE single-precision one of the scalar code.
struct M4 {
  __m128 v;
};
struct F4 {
  __m128 v;
  F4() = default;
  explicit F4(__m128 x) : v(x) {}
  explicit F4(float x) : v(_mm_set1_ps(x)) {}
};
inline F4 load4(const float* p) { return F4(_mm_loadu_ps(p)); }
inline void store4(float* p, F4 a) { _mm_storeu_ps(p, a.v); }
inline F4 operator+(F4 a, F4 b) { return F4(_mm_add_ps(a.v, b.v)); }
inline F4 operator-(F4 a, F4 b) { return F4(_mm_sub_ps(a.v, b.v)); }
inline F4 operator*(F4 a, F4 b) { return F4(_mm_mul_ps(a.v, b.v)); }
inline F4 operator/(F4 a, F4 b) { return F4(_mm_div_ps(a.v, b.v)); }
inline M4 operator>(F4 a, F4 b) { return {_mm_cmpgt_ps(a.v, b.v)}; }
inline M4 operator>=(F4 a, F4 b) { return {_mm_cmpge_ps(a.v, b.v)}; }
inline M4 operator<=(F4 a, F4 b) { return {_mm_cmple_ps(a.v, b.v)}; }
inline M4 mand(M4 a, M4 b) { return {_mm_and_ps(a.v, b.v)}; }
inline F4 keep(M4 m, F4 a) { return F4(_mm_and_ps(m.v, a.v)); }
// a > b ? a : b, exactly: maxps returns its second operand unless the first is greater.
inline F4 vmax(F4 a, F4 b) { return F4(_mm_max_ps(a.v, b.v)); }
inline F4 vabs(F4 a) { return F4(_mm_andnot_ps(_mm_set1_ps(-0.f), a.v)); }

/// Four interleaved RGB pixels (12 bytes, read exactly) as float r8, g8, b8 lanes.
inline void load_rgb4(const std::uint8_t* p, F4& r, F4& g, F4& b) {
  std::int32_t tail;
  std::memcpy(&tail, p + 8, 4);
  const __m128i bytes = _mm_unpacklo_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)),
                                           _mm_cvtsi32_si128(tail));
  const __m128i zero = _mm_setzero_si128();
  const __m128i lo = _mm_unpacklo_epi8(bytes, zero);
  const __m128i hi = _mm_unpackhi_epi8(bytes, zero);
  const __m128 v0 = _mm_cvtepi32_ps(_mm_unpacklo_epi16(lo, zero));    // r0 g0 b0 r1
  const __m128 v1 = _mm_cvtepi32_ps(_mm_unpackhi_epi16(lo, zero));    // g1 b1 r2 g2
  const __m128 v2 = _mm_cvtepi32_ps(_mm_unpacklo_epi16(hi, zero));    // b2 r3 g3 b3
  const __m128 ra = _mm_shuffle_ps(v1, v2, _MM_SHUFFLE(1, 1, 2, 2));  // r2 . r3 .
  r = F4(_mm_shuffle_ps(v0, ra, _MM_SHUFFLE(2, 0, 3, 0)));
  const __m128 ga = _mm_shuffle_ps(v0, v1, _MM_SHUFFLE(0, 0, 1, 1));  // g0 . g1 .
  const __m128 gb = _mm_shuffle_ps(v1, v2, _MM_SHUFFLE(2, 2, 3, 3));  // g2 . g3 .
  g = F4(_mm_shuffle_ps(ga, gb, _MM_SHUFFLE(2, 0, 2, 0)));
  const __m128 ba = _mm_shuffle_ps(v0, v1, _MM_SHUFFLE(1, 1, 2, 2));  // b0 . b1 .
  const __m128 bb = _mm_shuffle_ps(v2, v2, _MM_SHUFFLE(3, 3, 0, 0));  // b2 . b3 .
  b = F4(_mm_shuffle_ps(ba, bb, _MM_SHUFFLE(2, 0, 2, 0)));
}
#endif

/// Step 1 for one pixel (or four): fr, fg, fb = float r8, g8, b8; smax = max(s) as a float.
template <typename V>
inline void colour_features(V fr, V fg, V fb, V smax, V& I, V& R, V& G, V& B, V& Y) {
  const V s = (fr + fg) + fb;  // exact
  I = s * V(kInv765);
  const auto ok = mand(s * V(static_cast<float>(kColourLumaDivisor)) >= smax, s > V(0.f));
  const V inv = keep(ok, V(3.f) / vmax(s, V(1.f)));
  const V rr = fr * inv, gg = fg * inv, bb = fb * inv;
  const V half(0.5f), zero(0.f);
  R = vmax(rr - (gg + bb) * half, zero);
  G = vmax(gg - (rr + bb) * half, zero);
  B = vmax(bb - (rr + gg) * half, zero);
  Y = vmax(((rr + gg) * half - vabs(rr - gg) * half) - bb, zero);
}

/// Step 1 for the disparity: valid values (FLT_MIN <= d <= kMaxDisparity) kept, others 0.
template <typename V>
inline V disparity_value(V d) {
  return keep(mand(d >= V(FLT_MIN), d <= V(kMaxDisparity)), d);
}

inline float five(float a0, float a1, float a2, float a3, float a4) {
  return ((a0 + a4) + (a1 + a3) * 4.f) + a2 * 6.f;
}

// ----------------------------------------------------------------------------- row kernels
// Plain loops, written once (CAMPROJ_ALWAYS_INLINE bodies) and compiled for each ISA by the
// wrappers below; the compiler vectorises them without reassociating anything.

/// Vertical half of pyrDown: five filtered rows -> one output row (times 1 / 256).
CAMPROJ_ALWAYS_INLINE void pyr_col_body(const float* const* r, int w, float* __restrict out) {
  const float* __restrict r0 = r[0];
  const float* __restrict r1 = r[1];
  const float* __restrict r2 = r[2];
  const float* __restrict r3 = r[3];
  const float* __restrict r4 = r[4];
  const float k = 1.f / 256.f;
  for (int x = 0; x < w; ++x) out[x] = five(r0[x], r1[x], r2[x], r3[x], r4[x]) * k;
}

/// 9-tap FIR: out[x] = ((k0 s0[x] + k1 s1[x]) + ...) + k8 s8[x], |.| when take_abs.
CAMPROJ_ALWAYS_INLINE void fir9_body(const float* const* s, const float* k, int w, bool take_abs,
                                     float* __restrict out) {
  const float* __restrict s0 = s[0];
  const float* __restrict s1 = s[1];
  const float* __restrict s2 = s[2];
  const float* __restrict s3 = s[3];
  const float* __restrict s4 = s[4];
  const float* __restrict s5 = s[5];
  const float* __restrict s6 = s[6];
  const float* __restrict s7 = s[7];
  const float* __restrict s8 = s[8];
  const float k0 = k[0], k1 = k[1], k2 = k[2], k3 = k[3], k4 = k[4], k5 = k[5], k6 = k[6],
              k7 = k[7], k8 = k[8];
  if (take_abs) {
    for (int x = 0; x < w; ++x) {
      const float a = k0 * s0[x] + k1 * s1[x] + k2 * s2[x] + k3 * s3[x] + k4 * s4[x] + k5 * s5[x] +
                      k6 * s6[x] + k7 * s7[x] + k8 * s8[x];
      out[x] = std::fabs(a);
    }
  } else {
    for (int x = 0; x < w; ++x) {
      out[x] = k0 * s0[x] + k1 * s1[x] + k2 * s2[x] + k3 * s3[x] + k4 * s4[x] + k5 * s5[x] +
               k6 * s6[x] + k7 * s7[x] + k8 * s8[x];
    }
  }
}

enum class Combine { kNone, kDiff, kSum };

/// Vertical half of the bilinear resize: u = r0 b0 + r1 b1, then u, |c - u| or |c + u|.
CAMPROJ_ALWAYS_INLINE void lerp_body(const float* __restrict r0, const float* __restrict r1,
                                     float b0, float b1, const float* __restrict c, int w,
                                     Combine mode, float* __restrict out) {
  if (mode == Combine::kNone) {
    for (int x = 0; x < w; ++x) out[x] = r0[x] * b0 + r1[x] * b1;
  } else if (mode == Combine::kDiff) {
    for (int x = 0; x < w; ++x) out[x] = std::fabs(c[x] - (r0[x] * b0 + r1[x] * b1));
  } else {
    for (int x = 0; x < w; ++x) out[x] = std::fabs(c[x] + (r0[x] * b0 + r1[x] * b1));
  }
}

/// Horizontal half of the bilinear resize: t[x] = s[x0[x]] a0[x] + s[x1[x]] a1[x].
CAMPROJ_ALWAYS_INLINE void hlerp_body(const float* __restrict s, const int* __restrict x0,
                                      const int* __restrict x1, const float* __restrict a0,
                                      const float* __restrict a1, int w, float* __restrict t) {
  for (int x = 0; x < w; ++x) t[x] = s[x0[x]] * a0[x] + s[x1[x]] * a1[x];
}

/// Horizontal 3-maxima of a padded row (r[-1] and r[w] exist).
CAMPROJ_ALWAYS_INLINE void max3_body(const float* __restrict r, int w, float* __restrict out) {
  for (int x = 0; x < w; ++x) out[x] = vmax(vmax(r[x - 1], r[x]), r[x + 1]);
}

/// acc = acc + m * f.
CAMPROJ_ALWAYS_INLINE void axpy_body(float* __restrict acc, const float* __restrict m, float f,
                                     int n) {
  for (int i = 0; i < n; ++i) acc[i] = acc[i] + m[i] * f;
}

/// RG = R - G and BY = B - Y (step 3).
CAMPROJ_ALWAYS_INLINE void opponents_body(const float* __restrict R, const float* __restrict G,
                                          const float* __restrict B, const float* __restrict Y,
                                          int n, float* __restrict rg, float* __restrict by) {
  for (int i = 0; i < n; ++i) {
    rg[i] = R[i] - G[i];
    by[i] = B[i] - Y[i];
  }
}

/// O45 = |(C - S) - kappa G|, O135 = |(C + S) - kappa G| (step 3).
CAMPROJ_ALWAYS_INLINE void diagonals_body(const float* __restrict c, const float* __restrict s,
                                          const float* __restrict g, float kappa, int n,
                                          float* __restrict o45, float* __restrict o135) {
  for (int i = 0; i < n; ++i) {
    const float kg = kappa * g[i];
    o45[i] = std::fabs((c[i] - s[i]) - kg);
    o135[i] = std::fabs((c[i] + s[i]) - kg);
  }
}

/// S = ((W0 M0 + W1 M1) + W2 M2) + W3 M3 (step 6).
CAMPROJ_ALWAYS_INLINE void weighted_sum_body(const float* __restrict m, const float* wts, int n,
                                             float* __restrict out) {
  const float* __restrict m0 = m;
  const float* __restrict m1 = m + n;
  const float* __restrict m2 = m + 2 * n;
  const float* __restrict m3 = m + 3 * n;
  const float w0 = wts[0], w1 = wts[1], w2 = wts[2], w3 = wts[3];
  for (int i = 0; i < n; ++i) out[i] = ((w0 * m0[i] + w1 * m1[i]) + w2 * m2[i]) + w3 * m3[i];
}

/// out = a * f, or a / d (step 6's normalisation) when divide.
CAMPROJ_ALWAYS_INLINE void scale_body(const float* __restrict a, float f, bool divide, int n,
                                      float* __restrict out) {
  if (divide) {
    for (int i = 0; i < n; ++i) out[i] = a[i] / f;
  } else {
    for (int i = 0; i < n; ++i) out[i] = a[i] * f;
  }
}

/// Level-0 features of one row (step 1): out = I, R, G, B, Y, D rows of W floats, with
/// D = disparity_value(d) * dscale (dscale = float(1 / max valid d), or 0).
CAMPROJ_ALWAYS_INLINE void features_tail(const std::uint8_t* px, const float* d, int x0, int W,
                                         float smax, float dscale, float* const* out) {
  for (int x = x0; x < W; ++x) {
    colour_features(static_cast<float>(px[3 * x]), static_cast<float>(px[3 * x + 1]),
                    static_cast<float>(px[3 * x + 2]), smax, out[0][x], out[1][x], out[2][x],
                    out[3][x], out[4][x]);
    out[kDisparityMap][x] = disparity_value(d[x]) * dscale;
  }
}

void features_row_base(const std::uint8_t* px, const float* d, int W, float smax, float dscale,
                       float* const* out) {
  int x = 0;
#if CAMPROJ_SALIENCY_SSE2
  const F4 smax4(smax), dscale4(dscale);
  for (; x + 4 <= W; x += 4) {
    F4 fr, fg, fb, I, R, G, B, Y;
    load_rgb4(px + 3 * x, fr, fg, fb);
    colour_features(fr, fg, fb, smax4, I, R, G, B, Y);
    store4(out[0] + x, I);
    store4(out[1] + x, R);
    store4(out[2] + x, G);
    store4(out[3] + x, B);
    store4(out[4] + x, Y);
    store4(out[kDisparityMap] + x, disparity_value(load4(d + x)) * dscale4);
  }
#endif
  features_tail(px, d, x, W, smax, dscale, out);
}

/// Horizontal half of pyrDown on a reflect-padded row p (p[j] = src[j - 2]), wd outputs;
/// p holds 2 wd + 4 floats (the last one may be read, never used).
void pyr_row_base(const float* p, int wd, float* out) {
  int x = 0;
#if CAMPROJ_SALIENCY_SSE2
  const __m128 four = _mm_set1_ps(4.f), six = _mm_set1_ps(6.f);
  for (; x + 4 <= wd; x += 4) {  // reads p[2x .. 2x + 11] (p holds 2 wd + 4 floats)
    const float* q = p + 2 * x;
    const __m128 l0 = _mm_loadu_ps(q), l1 = _mm_loadu_ps(q + 4), l2 = _mm_loadu_ps(q + 8);
    const __m128 m0 = _mm_loadu_ps(q + 2), m1 = _mm_loadu_ps(q + 6);
    const __m128 a0 = _mm_shuffle_ps(l0, l1, _MM_SHUFFLE(2, 0, 2, 0));  // q0 q2 q4 q6
    const __m128 a1 = _mm_shuffle_ps(l0, l1, _MM_SHUFFLE(3, 1, 3, 1));  // q1 q3 q5 q7
    const __m128 a2 = _mm_shuffle_ps(m0, m1, _MM_SHUFFLE(2, 0, 2, 0));  // q2 q4 q6 q8
    const __m128 a3 = _mm_shuffle_ps(m0, m1, _MM_SHUFFLE(3, 1, 3, 1));  // q3 q5 q7 q9
    const __m128 a4 = _mm_shuffle_ps(l1, l2, _MM_SHUFFLE(2, 0, 2, 0));  // q4 q6 q8 q10
    const __m128 t = _mm_add_ps(_mm_add_ps(a0, a4), _mm_mul_ps(_mm_add_ps(a1, a3), four));
    _mm_storeu_ps(out + x, _mm_add_ps(t, _mm_mul_ps(a2, six)));
  }
#endif
  for (; x < wd; ++x) {
    out[x] = five(p[2 * x], p[2 * x + 1], p[2 * x + 2], p[2 * x + 3], p[2 * x + 4]);
  }
}

/// Writes to out (room for w) the offsets base + x of the row's N(.) candidates: v > 0 and
/// v >= the 3x3 maximum (from the horizontal 3-maxima h0, h1, h2 of rows y - 1, y, y + 1);
/// returns their number.
int candidates_base(const float* r, const float* h0, const float* h1, const float* h2, int w,
                    int base, int* out) {
  int n = 0;
  int x = 0;
#if CAMPROJ_SALIENCY_SSE2
  const F4 zero(0.f);
  for (; x + 4 <= w; x += 4) {
    const F4 v = load4(r + x);
    const F4 m3 = vmax(vmax(load4(h0 + x), load4(h1 + x)), load4(h2 + x));
    int bits = _mm_movemask_ps(mand(v >= m3, v > zero).v);
    for (int j = 0; bits != 0; ++j, bits >>= 1) {
      if (bits & 1) out[n++] = base + x + j;
    }
  }
#endif
  for (; x < w; ++x) {
    const float v = r[x];
    if (v > 0.f && v >= vmax(vmax(h0[x], h1[x]), h2[x])) out[n++] = base + x;
  }
  return n;
}

/// max over the pixels of r8 + g8 + b8 (interleaved RGB, n pixels).
int max_rgb_sum(const std::uint8_t* px, std::size_t n) {
  const std::size_t nb = 3 * n;
  std::size_t i = 0;
  int best = 0;
#if CAMPROJ_SALIENCY_SSE2
  // Every byte position j gets b[j] + b[j+1] + b[j+2] (16-bit lanes); the pixel starts
  // (j = 0 mod 3) are kept by a mask per 16-byte chunk of a 48-byte (16-pixel) block.
  __m128i keep_lo[3], keep_hi[3];
  for (int c = 0; c < 3; ++c) {
    alignas(16) std::int16_t lo[8], hi[8];
    for (int k = 0; k < 8; ++k) {
      lo[k] = (16 * c + k) % 3 == 0 ? -1 : 0;
      hi[k] = (16 * c + 8 + k) % 3 == 0 ? -1 : 0;
    }
    keep_lo[c] = _mm_load_si128(reinterpret_cast<const __m128i*>(lo));
    keep_hi[c] = _mm_load_si128(reinterpret_cast<const __m128i*>(hi));
  }
  const __m128i zero = _mm_setzero_si128();
  __m128i acc = zero;
  for (; i + 50 <= nb; i += 48) {  // reads bytes i .. i + 49
    for (int c = 0; c < 3; ++c) {
      const std::uint8_t* q = px + i + 16 * c;
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q));
      const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 1));
      const __m128i d = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 2));
      const __m128i lo =
          _mm_add_epi16(_mm_add_epi16(_mm_unpacklo_epi8(a, zero), _mm_unpacklo_epi8(b, zero)),
                        _mm_unpacklo_epi8(d, zero));
      const __m128i hi =
          _mm_add_epi16(_mm_add_epi16(_mm_unpackhi_epi8(a, zero), _mm_unpackhi_epi8(b, zero)),
                        _mm_unpackhi_epi8(d, zero));
      acc = _mm_max_epi16(acc, _mm_and_si128(lo, keep_lo[c]));
      acc = _mm_max_epi16(acc, _mm_and_si128(hi, keep_hi[c]));
    }
  }
  alignas(16) std::int16_t t[8];
  _mm_store_si128(reinterpret_cast<__m128i*>(t), acc);
  for (int k = 0; k < 8; ++k) best = std::max(best, static_cast<int>(t[k]));
#endif
  for (std::size_t p = i / 3; p < n; ++p) {
    best = std::max(best, px[3 * p] + px[3 * p + 1] + px[3 * p + 2]);
  }
  return best;
}

/// Maximum of n non-negative, non-NaN floats (0 for n = 0).
float max_of(const float* p, int n) {
  float m = 0.f;
  int i = 0;
#if CAMPROJ_SALIENCY_SSE2
  F4 m0(0.f), m1(0.f);  // two chains: maxps has a 4-cycle latency
  for (; i + 8 <= n; i += 8) {
    m0 = vmax(load4(p + i), m0);
    m1 = vmax(load4(p + i + 4), m1);
  }
  float t[4];
  store4(t, vmax(m0, m1));
  m = vmax(vmax(t[0], t[1]), vmax(t[2], t[3]));
#endif
  for (; i < n; ++i) m = vmax(p[i], m);
  return m;
}

/// max of disparity_value over n values (0 when none is valid): D's scale (step 1).
float max_disparity(const float* d, std::size_t n) {
  float m = 0.f;
  std::size_t i = 0;
#if CAMPROJ_SALIENCY_SSE2
  F4 m0(0.f), m1(0.f);  // two chains, as in max_of
  for (; i + 8 <= n; i += 8) {
    m0 = vmax(disparity_value(load4(d + i)), m0);
    m1 = vmax(disparity_value(load4(d + i + 4)), m1);
  }
  float t[4];
  store4(t, vmax(m0, m1));
  m = vmax(vmax(t[0], t[1]), vmax(t[2], t[3]));
#endif
  for (; i < n; ++i) m = vmax(disparity_value(d[i]), m);
  return m;
}

#if CAMPROJ_SALIENCY_AVX2
/// features_row_base with eight lanes (AVX2): the same operations, in the same order.
CAMPROJ_AVX2_TARGET void features_row_avx2(const std::uint8_t* px, const float* d, int W,
                                           float smax, float dscale, float* const* out) {
  // Byte shuffles that gather the r, g, b bytes of 8 pixels from bytes 0-15 and 8-23.
  const __m128i r_lo = _mm_setr_epi8(0, 3, 6, 9, 12, 15, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m128i r_hi =
      _mm_setr_epi8(-1, -1, -1, -1, -1, -1, 10, 13, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m128i g_lo = _mm_setr_epi8(1, 4, 7, 10, 13, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m128i g_hi = _mm_setr_epi8(-1, -1, -1, -1, -1, 8, 11, 14, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m128i b_lo = _mm_setr_epi8(2, 5, 8, 11, 14, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m128i b_hi = _mm_setr_epi8(-1, -1, -1, -1, -1, 9, 12, 15, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m256 smax8 = _mm256_set1_ps(smax);
  const __m256 ten = _mm256_set1_ps(static_cast<float>(kColourLumaDivisor));
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f);
  const __m256 three = _mm256_set1_ps(3.f), c765 = _mm256_set1_ps(kInv765);
  const __m256 half = _mm256_set1_ps(0.5f), sign = _mm256_set1_ps(-0.f);
  const __m256 dmin = _mm256_set1_ps(FLT_MIN), dmax = _mm256_set1_ps(kMaxDisparity);
  const __m256 dscale8 = _mm256_set1_ps(dscale);
  int x = 0;
  for (; x + 8 <= W; x += 8) {
    const std::uint8_t* q = px + 3 * x;
    const __m128i lo = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q));
    const __m128i hi = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 8));
    const __m128i r8 = _mm_or_si128(_mm_shuffle_epi8(lo, r_lo), _mm_shuffle_epi8(hi, r_hi));
    const __m128i g8 = _mm_or_si128(_mm_shuffle_epi8(lo, g_lo), _mm_shuffle_epi8(hi, g_hi));
    const __m128i b8 = _mm_or_si128(_mm_shuffle_epi8(lo, b_lo), _mm_shuffle_epi8(hi, b_hi));
    const __m256 fr = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(r8));
    const __m256 fg = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(g8));
    const __m256 fb = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(b8));
    // colour_features, lane by lane
    const __m256 s = _mm256_add_ps(_mm256_add_ps(fr, fg), fb);
    _mm256_storeu_ps(out[0] + x, _mm256_mul_ps(s, c765));
    const __m256 ok = _mm256_and_ps(_mm256_cmp_ps(_mm256_mul_ps(s, ten), smax8, _CMP_GE_OQ),
                                    _mm256_cmp_ps(s, zero, _CMP_GT_OQ));
    const __m256 inv = _mm256_and_ps(ok, _mm256_div_ps(three, _mm256_max_ps(s, one)));
    const __m256 rr = _mm256_mul_ps(fr, inv), gg = _mm256_mul_ps(fg, inv);
    const __m256 bb = _mm256_mul_ps(fb, inv);
    const __m256 R = _mm256_sub_ps(rr, _mm256_mul_ps(_mm256_add_ps(gg, bb), half));
    const __m256 G = _mm256_sub_ps(gg, _mm256_mul_ps(_mm256_add_ps(rr, bb), half));
    const __m256 rg_half = _mm256_mul_ps(_mm256_add_ps(rr, gg), half);
    const __m256 B = _mm256_sub_ps(bb, rg_half);
    const __m256 absd = _mm256_andnot_ps(sign, _mm256_sub_ps(rr, gg));
    const __m256 Y = _mm256_sub_ps(_mm256_sub_ps(rg_half, _mm256_mul_ps(absd, half)), bb);
    _mm256_storeu_ps(out[1] + x, _mm256_max_ps(R, zero));  // R > 0 ? R : 0
    _mm256_storeu_ps(out[2] + x, _mm256_max_ps(G, zero));
    _mm256_storeu_ps(out[3] + x, _mm256_max_ps(B, zero));
    _mm256_storeu_ps(out[4] + x, _mm256_max_ps(Y, zero));
    const __m256 dv = _mm256_loadu_ps(d + x);
    const __m256 valid =
        _mm256_and_ps(_mm256_cmp_ps(dv, dmin, _CMP_GE_OQ), _mm256_cmp_ps(dv, dmax, _CMP_LE_OQ));
    _mm256_storeu_ps(out[kDisparityMap] + x, _mm256_mul_ps(_mm256_and_ps(valid, dv), dscale8));
  }
  features_tail(px, d, x, W, smax, dscale, out);
}

// The even / odd floats of a, b (16 consecutive floats), in order: vshufps works within
// 128-bit halves, vpermpd puts the four 64-bit pairs back in order.
CAMPROJ_AVX2_TARGET inline __m256 even8(__m256 a, __m256 b) {
  return _mm256_castpd_ps(_mm256_permute4x64_pd(
      _mm256_castps_pd(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0))), 0xD8));
}
CAMPROJ_AVX2_TARGET inline __m256 odd8(__m256 a, __m256 b) {
  return _mm256_castpd_ps(_mm256_permute4x64_pd(
      _mm256_castps_pd(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1))), 0xD8));
}

/// pyr_row_base with eight lanes (AVX2).
CAMPROJ_AVX2_TARGET void pyr_row_avx2(const float* p, int wd, float* out) {
  const __m256 four = _mm256_set1_ps(4.f), six = _mm256_set1_ps(6.f);
  int x = 0;
  for (; x + 8 <= wd; x += 8) {  // reads p[2x .. 2x + 19] (p holds 2 wd + 4 floats)
    const float* q = p + 2 * x;
    const __m256 l0 = _mm256_loadu_ps(q), l1 = _mm256_loadu_ps(q + 8);
    const __m256 m0 = _mm256_loadu_ps(q + 2), m1 = _mm256_loadu_ps(q + 10);
    const __m256 n0 = _mm256_loadu_ps(q + 4), n1 = _mm256_loadu_ps(q + 12);
    const __m256 a0 = even8(l0, l1), a1 = odd8(l0, l1);
    const __m256 a2 = even8(m0, m1), a3 = odd8(m0, m1);
    const __m256 a4 = even8(n0, n1);
    const __m256 t =
        _mm256_add_ps(_mm256_add_ps(a0, a4), _mm256_mul_ps(_mm256_add_ps(a1, a3), four));
    _mm256_storeu_ps(out + x, _mm256_add_ps(t, _mm256_mul_ps(a2, six)));
  }
  // Tails stay in this function: calling legacy-SSE code with the upper YMM halves dirty
  // would stall it (the compiler does not always put a vzeroupper before a tail call).
  for (; x < wd; ++x) {
    out[x] = five(p[2 * x], p[2 * x + 1], p[2 * x + 2], p[2 * x + 3], p[2 * x + 4]);
  }
}

/// candidates_base with eight lanes (AVX2).
CAMPROJ_AVX2_TARGET int candidates_avx2(const float* r, const float* h0, const float* h1,
                                        const float* h2, int w, int base, int* out) {
  const __m256 zero = _mm256_setzero_ps();
  int n = 0;
  int x = 0;
  for (; x + 8 <= w; x += 8) {
    const __m256 v = _mm256_loadu_ps(r + x);
    const __m256 m3 = _mm256_max_ps(_mm256_max_ps(_mm256_loadu_ps(h0 + x), _mm256_loadu_ps(h1 + x)),
                                    _mm256_loadu_ps(h2 + x));
    int bits = _mm256_movemask_ps(
        _mm256_and_ps(_mm256_cmp_ps(v, m3, _CMP_GE_OQ), _mm256_cmp_ps(v, zero, _CMP_GT_OQ)));
    while (bits != 0) {
      out[n++] = base + x + __builtin_ctz(static_cast<unsigned>(bits));
      bits &= bits - 1;
    }
  }
  for (; x < w; ++x) {  // the tail in this function (see pyr_row_avx2)
    const float v = r[x];
    if (v > 0.f && v >= vmax(vmax(h0[x], h1[x]), h2[x])) out[n++] = base + x;
  }
  return n;
}

/// max_rgb_sum with AVX2: 16-bit sums of b[j] + b[j+1] + b[j+2] for 16 byte positions at a
/// time, masked to the pixel starts (the pattern repeats every 48 bytes).
CAMPROJ_AVX2_TARGET int max_rgb_sum_avx2(const std::uint8_t* px, std::size_t n) {
  const std::size_t nb = 3 * n;
  __m256i keep[3];
  for (int c = 0; c < 3; ++c) {
    alignas(32) std::int16_t m[16];
    for (int k = 0; k < 16; ++k) m[k] = (16 * c + k) % 3 == 0 ? -1 : 0;
    keep[c] = _mm256_load_si256(reinterpret_cast<const __m256i*>(m));
  }
  __m256i acc = _mm256_setzero_si256();
  std::size_t i = 0;
  for (; i + 50 <= nb; i += 48) {  // reads bytes i .. i + 49
    for (int c = 0; c < 3; ++c) {
      const std::uint8_t* q = px + i + 16 * c;
      const __m256i a = _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q)));
      const __m256i b =
          _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 1)));
      const __m256i d =
          _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q + 2)));
      const __m256i sum = _mm256_add_epi16(_mm256_add_epi16(a, b), d);
      acc = _mm256_max_epi16(acc, _mm256_and_si256(sum, keep[c]));
    }
  }
  alignas(32) std::int16_t t[16];
  _mm256_store_si256(reinterpret_cast<__m256i*>(t), acc);
  int best = 0;
  for (int k = 0; k < 16; ++k) best = std::max(best, static_cast<int>(t[k]));
  for (std::size_t p = i / 3; p < n; ++p) {
    best = std::max(best, px[3 * p] + px[3 * p + 1] + px[3 * p + 2]);
  }
  return best;
}
#endif

/// The row kernels of one ISA.
struct Kernels {
  int (*max_rgb_sum)(const std::uint8_t*, std::size_t);
  void (*features_row)(const std::uint8_t*, const float*, int, float, float, float* const*);
  void (*pyr_row)(const float*, int, float*);
  void (*pyr_col)(const float* const*, int, float*);
  void (*fir9)(const float* const*, const float*, int, bool, float*);
  void (*lerp)(const float*, const float*, float, float, const float*, int, Combine, float*);
  void (*hlerp)(const float*, const int*, const int*, const float*, const float*, int, float*);
  void (*max3)(const float*, int, float*);
  int (*candidates)(const float*, const float*, const float*, const float*, int, int, int*);
  void (*axpy)(float*, const float*, float, int);
  void (*opponents)(const float*, const float*, const float*, const float*, int, float*, float*);
  void (*diagonals)(const float*, const float*, const float*, float, int, float*, float*);
  void (*weighted_sum)(const float*, const float*, int, float*);
  void (*scale)(const float*, float, bool, int, float*);
};

// One wrapper per ISA around each plain-loop body.
#define CAMPROJ_SALIENCY_KERNEL(NAME, PARAMS, ARGS) \
  void NAME##_base PARAMS { NAME##_body ARGS; }     \
  CAMPROJ_SALIENCY_KERNEL_AVX2(NAME, PARAMS, ARGS)
#if CAMPROJ_SALIENCY_AVX2
#define CAMPROJ_SALIENCY_KERNEL_AVX2(NAME, PARAMS, ARGS) \
  CAMPROJ_AVX2_TARGET void NAME##_avx2 PARAMS { NAME##_body ARGS; }
#else
#define CAMPROJ_SALIENCY_KERNEL_AVX2(NAME, PARAMS, ARGS)
#endif

CAMPROJ_SALIENCY_KERNEL(pyr_col, (const float* const* r, int w, float* out), (r, w, out))
CAMPROJ_SALIENCY_KERNEL(fir9, (const float* const* s, const float* k, int w, bool a, float* o),
                        (s, k, w, a, o))
CAMPROJ_SALIENCY_KERNEL(lerp,
                        (const float* r0, const float* r1, float b0, float b1, const float* c,
                         int w, Combine m, float* o),
                        (r0, r1, b0, b1, c, w, m, o))
CAMPROJ_SALIENCY_KERNEL(hlerp,
                        (const float* s, const int* x0, const int* x1, const float* a0,
                         const float* a1, int w, float* t),
                        (s, x0, x1, a0, a1, w, t))
CAMPROJ_SALIENCY_KERNEL(max3, (const float* r, int w, float* o), (r, w, o))
CAMPROJ_SALIENCY_KERNEL(axpy, (float* a, const float* m, float f, int n), (a, m, f, n))
CAMPROJ_SALIENCY_KERNEL(opponents,
                        (const float* R, const float* G, const float* B, const float* Y, int n,
                         float* rg, float* by),
                        (R, G, B, Y, n, rg, by))
CAMPROJ_SALIENCY_KERNEL(diagonals,
                        (const float* c, const float* s, const float* g, float k, int n, float* a,
                         float* b),
                        (c, s, g, k, n, a, b))
CAMPROJ_SALIENCY_KERNEL(weighted_sum, (const float* m, const float* w, int n, float* o),
                        (m, w, n, o))
CAMPROJ_SALIENCY_KERNEL(scale, (const float* a, float f, bool d, int n, float* o), (a, f, d, n, o))

#undef CAMPROJ_SALIENCY_KERNEL
#undef CAMPROJ_SALIENCY_KERNEL_AVX2

constexpr Kernels kBaseKernels = {
    max_rgb_sum,    features_row_base, pyr_row_base,      pyr_col_base,    fir9_base,
    lerp_base,      hlerp_base,        max3_base,         candidates_base, axpy_base,
    opponents_base, diagonals_base,    weighted_sum_base, scale_base,
};

#if CAMPROJ_SALIENCY_AVX2
constexpr Kernels kAvx2Kernels = {
    max_rgb_sum_avx2, features_row_avx2, pyr_row_avx2,      pyr_col_avx2,    fir9_avx2,
    lerp_avx2,        hlerp_avx2,        max3_avx2,         candidates_avx2, axpy_avx2,
    opponents_avx2,   diagonals_avx2,    weighted_sum_avx2, scale_avx2,
};
#endif

/// The kernels for this CPU: AVX2 where the CPU (and OS) support it, unless
/// CAMPROJ_SALIENCY_ISA=baseline.
const Kernels& kernels() {
  static const Kernels* chosen = [] {
    const char* isa = std::getenv("CAMPROJ_SALIENCY_ISA");
    const bool baseline = isa != nullptr && std::string(isa) == "baseline";
#if CAMPROJ_SALIENCY_AVX2
    if (!baseline && __builtin_cpu_supports("avx2")) return &kAvx2Kernels;
#else
    (void)baseline;
#endif
    return &kBaseKernels;
  }();
  return *chosen;
}

// ------------------------------------------------------------------------------- workspace

/// A float image, row-major with a row stride; storage grows and is then reused.
struct Plane {
  int h = 0, w = 0, stride = 0;
  std::vector<float> v;
  void shape(int rows, int cols) {
    h = rows;
    w = cols;
    stride = cols;
    const std::size_t n = static_cast<std::size_t>(h) * static_cast<std::size_t>(w);
    if (v.size() < n) v.resize(n);
  }
  float* row(int y) { return v.data() + static_cast<std::ptrdiff_t>(y) * stride; }
  const float* row(int y) const { return v.data() + static_cast<std::ptrdiff_t>(y) * stride; }
};

/// A level-2 map with a one-pixel border of -1 around it (for the 3x3 local-maximum test:
/// every map value is >= 0, so a border neighbour never counts).
struct PaddedMap {
  int h = 0, w = 0, stride = 0;
  std::vector<float> v;
  void shape(int rows, int cols) {
    h = rows;
    w = cols;
    stride = cols + 2;
    const std::size_t n = static_cast<std::size_t>(h + 2) * static_cast<std::size_t>(stride);
    if (v.size() != n) v.assign(n, 0.f);
    std::fill(v.begin(), v.begin() + stride, -1.f);
    std::fill(v.end() - stride, v.end(), -1.f);
    for (int y = 1; y <= h; ++y) {
      v[static_cast<std::size_t>(y) * stride] = -1.f;
      v[static_cast<std::size_t>(y) * stride + stride - 1] = -1.f;
    }
  }
  float* row(int y) { return v.data() + static_cast<std::ptrdiff_t>(y + 1) * stride + 1; }
  const float* row(int y) const {
    return v.data() + static_cast<std::ptrdiff_t>(y + 1) * stride + 1;
  }
};

/// Bilinear sampling along one axis, n_src -> n_dst (step 4 of the header).
struct LinearTable {
  int ns = -1, nd = -1;
  std::vector<int> i0, i1;
  std::vector<float> w0, w1;
  void build(int n_src, int n_dst) {
    ns = n_src;
    nd = n_dst;
    i0.resize(nd);
    i1.resize(nd);
    w0.resize(nd);
    w1.resize(nd);
    const double scale = static_cast<double>(ns) / static_cast<double>(nd);
    for (int d = 0; d < nd; ++d) {
      const float f = static_cast<float>((d + 0.5) * scale - 0.5);
      int i = static_cast<int>(std::floor(f));
      float fr = f - static_cast<float>(i);
      if (i < 0 || i >= ns - 1) {
        i = std::min(std::max(i, 0), ns - 1);
        fr = 0.f;
      }
      i0[d] = i;
      i1[d] = std::min(i + 1, ns - 1);
      w0[d] = 1.f - fr;
      w1[d] = fr;
    }
  }
};

/// The 1-D Gabor factors of step 3, computed once in double and stored as float.
struct Gabor {
  float g[kTaps], h0[kTaps], gc[kTaps], gs[kTaps];
  float kappa45;
  Gabor() {
    double gd[kTaps], xs[kTaps];
    double total = 0.0;
    for (int j = 0; j < kTaps; ++j) {
      xs[j] = static_cast<double>(j - kGaborRadius);
      gd[j] = std::exp(-(xs[j] * xs[j]) / (2.0 * kGaborSigma * kGaborSigma));
      total = total + gd[j];
    }
    for (int j = 0; j < kTaps; ++j) gd[j] = gd[j] / total;
    const double pi = 3.141592653589793;
    const double k = 2.0 * pi / kGaborLambda;
    double kappa0 = 0.0;
    for (int j = 0; j < kTaps; ++j) kappa0 = kappa0 + gd[j] * std::cos(k * xs[j]);
    const double a = k / std::sqrt(2.0);
    double sc = 0.0, ss = 0.0;
    for (int j = 0; j < kTaps; ++j) {
      const double c = gd[j] * std::cos(a * xs[j]);
      const double s = gd[j] * std::sin(a * xs[j]);
      g[j] = static_cast<float>(gd[j]);
      h0[j] = static_cast<float>(gd[j] * (std::cos(k * xs[j]) - kappa0));
      gc[j] = static_cast<float>(c);
      gs[j] = static_cast<float>(s);
      sc = sc + c;
      ss = ss + s;
    }
    kappa45 = static_cast<float>(sc * sc - ss * ss);
  }
};

const Gabor& gabor() {
  static const Gabor kernels;
  return kernels;
}

struct Workspace {
  Plane pyr[kLevel0Maps][kLevels];    // levels 1..8 of I, R, G, B, Y, D
  Plane rg[kLevels], by[kLevels];     // levels 2..8
  Plane ori[kOrientations][kLevels];  // levels 2..8
  Plane hg, hh, hc, hs, cc, ss, gg;   // Gabor passes of one level
  Plane tmp, tmp2;                    // resize rows, level-c feature maps
  std::vector<float> pad;             // one reflect-padded row
  std::vector<float> feat;            // level-0 feature rows, padded
  std::vector<float> ring;            // horizontally filtered level-0 rows
  PaddedMap fm, acc[kFeatures];
  std::vector<float> hmax;         // N(.): three rows of horizontal 3-maxima
  std::vector<int> cand;           // N(.): candidates (offsets in the padded map)...
  int ncand = 0;                   // ...of which the first ncand are in use
  std::deque<LinearTable> tables;  // references stay valid as it grows

  const LinearTable& table(int ns, int nd) {
    for (const LinearTable& t : tables) {
      if (t.ns == ns && t.nd == nd) return t;
    }
    tables.emplace_back();
    tables.back().build(ns, nd);
    return tables.back();
  }
};

Workspace& workspace() {
  thread_local Workspace ws;
  return ws;
}

/// p[j] = src[reflect101(j - pad)] for j in [0, n): the row src (length w) padded on both
/// sides for a filter; n <= w + 2 pad.
inline void pad_row(const float* src, int w, int pad, int n, float* p) {
  const int interior = std::min(w, n - pad);
  std::memcpy(p + pad, src, sizeof(float) * static_cast<std::size_t>(interior));
  for (int j = 0; j < pad; ++j) p[j] = src[reflect101(j - pad, w)];
  for (int j = pad + w; j < n; ++j) p[j] = src[reflect101(j - pad, w)];
}

// ------------------------------------------------------------------------------- pyramids

/// One pyramid step, src -> dst (step 2).
void pyr_down(const Kernels& k, const Plane& src, Plane& dst, Workspace& ws) {
  const int hs = src.h, wsrc = src.w;
  const int hd = (hs + 1) / 2, wd = (wsrc + 1) / 2;
  const int np = 2 * wd + 3;
  ws.pad.resize(static_cast<std::size_t>(np) + 1);
  ws.tmp.shape(hs, wd);
  float* p = ws.pad.data();
  p[np] = 0.f;
  for (int y = 0; y < hs; ++y) {
    pad_row(src.row(y), wsrc, 2, np, p);
    k.pyr_row(p, wd, ws.tmp.row(y));
  }
  dst.shape(hd, wd);
  for (int y = 0; y < hd; ++y) {
    const float* r[5];
    for (int j = 0; j < 5; ++j) r[j] = ws.tmp.row(reflect101(2 * y - 2 + j, hs));
    k.pyr_col(r, wd, dst.row(y));
  }
}

/// Level 0 -> level 1 of I, R, G, B, Y and the disparity, steps 1 + 2.
void level0_to_level1(const Kernels& k, const ConstU8Map& rgb, const ConstFMap& disparity, int smax,
                      float dscale, Workspace& ws) {
  const int H = static_cast<int>(rgb.rows());
  const int W = static_cast<int>(disparity.cols());
  const int h1 = H / 2, w1 = W / 2;
  const int pw = W + 4;  // a padded feature row: p[j] = f[j - 2], 2 w1 + 4 = W + 4 floats
  ws.feat.resize(static_cast<std::size_t>(kLevel0Maps) * pw);
  ws.ring.resize(static_cast<std::size_t>(5) * kLevel0Maps * w1);
  int tag[5] = {-1, -1, -1, -1, -1};
  for (int m = 0; m < kLevel0Maps; ++m) ws.pyr[m][1].shape(h1, w1);
  float* rows_out[kLevel0Maps];
  for (int m = 0; m < kLevel0Maps; ++m) rows_out[m] = ws.feat.data() + m * pw + 2;
  const float smax_f = static_cast<float>(smax);

  auto ring_row = [&](int map, int r) {
    return ws.ring.data() + (static_cast<std::size_t>(r % 5) * kLevel0Maps + map) * w1;
  };
  auto filtered_row = [&](int r) {  // features of level-0 row r, filtered horizontally
    if (tag[r % 5] == r) return;
    tag[r % 5] = r;
    k.features_row(rgb.data() + static_cast<std::ptrdiff_t>(r) * 3 * W,
                   disparity.data() + static_cast<std::ptrdiff_t>(r) * W, W, smax_f, dscale,
                   rows_out);
    for (int m = 0; m < kLevel0Maps; ++m) {
      float* p = rows_out[m] - 2;
      p[0] = p[4];  // reflect-101: f[-2] = f[2], f[-1] = f[1], f[W] = f[W-2], f[W+1] = f[W-3]
      p[1] = p[3];
      p[W + 2] = p[W];
      p[W + 3] = p[W - 1];
      k.pyr_row(p, w1, ring_row(m, r));
    }
  };

  for (int y = 0; y < h1; ++y) {
    int rows[5];
    for (int j = 0; j < 5; ++j) {
      rows[j] = reflect101(2 * y - 2 + j, H);
      filtered_row(rows[j]);
    }
    for (int m = 0; m < kLevel0Maps; ++m) {
      Plane& out = ws.pyr[m][1];
      const float* r[5];
      for (int j = 0; j < 5; ++j) r[j] = ring_row(m, rows[j]);
      k.pyr_col(r, w1, out.row(y));
    }
  }
}

// ----------------------------------------------------------------------------- orientation

/// 9-tap horizontal correlation with reflect-101 borders.
void hconv9(const Kernels& k, const Plane& src, const float* taps, Plane& dst, Workspace& ws) {
  const int h = src.h, w = src.w;
  const int np = w + 2 * kGaborRadius;
  ws.pad.resize(static_cast<std::size_t>(np));
  float* p = ws.pad.data();
  dst.shape(h, w);
  const float* s[kTaps];
  for (int j = 0; j < kTaps; ++j) s[j] = p + j;
  for (int y = 0; y < h; ++y) {
    pad_row(src.row(y), w, kGaborRadius, np, p);
    k.fir9(s, taps, w, false, dst.row(y));
  }
}

/// 9-tap vertical correlation with reflect-101 borders; |.| of the result when take_abs.
void vconv9(const Kernels& k, const Plane& src, const float* taps, bool take_abs, Plane& dst) {
  const int h = src.h, w = src.w;
  dst.shape(h, w);
  for (int y = 0; y < h; ++y) {
    const float* s[kTaps];
    for (int j = 0; j < kTaps; ++j) s[j] = src.row(reflect101(y - kGaborRadius + j, h));
    k.fir9(s, taps, w, take_abs, dst.row(y));
  }
}

/// The four orientation maps of one intensity level (step 3).
void orientation_level(const Kernels& k, const Plane& I, int level, Workspace& ws) {
  const Gabor& gk = gabor();
  hconv9(k, I, gk.g, ws.hg, ws);
  hconv9(k, I, gk.h0, ws.hh, ws);
  hconv9(k, I, gk.gc, ws.hc, ws);
  hconv9(k, I, gk.gs, ws.hs, ws);
  vconv9(k, ws.hh, gk.g, true, ws.ori[0][level]);
  vconv9(k, ws.hg, gk.h0, true, ws.ori[2][level]);
  vconv9(k, ws.hc, gk.gc, false, ws.cc);
  vconv9(k, ws.hs, gk.gs, false, ws.ss);
  vconv9(k, ws.hg, gk.g, false, ws.gg);
  Plane& o45 = ws.ori[1][level];
  Plane& o135 = ws.ori[3][level];
  o45.shape(I.h, I.w);
  o135.shape(I.h, I.w);
  k.diagonals(ws.cc.v.data(), ws.ss.v.data(), ws.gg.v.data(), gk.kappa45, I.h * I.w, o45.v.data(),
              o135.v.data());
}

// --------------------------------------------------------------------------------- N(.)

/// N(.)'s local-maximum candidates of a padded map, collected row by row as the rows become
/// available: pixels v > 0 that are >= their 3x3 neighbourhood, found from horizontal
/// 3-maxima of rows y-1, y, y+1 (a three-row ring).
class CandidateScan {
 public:
  CandidateScan(const Kernels& k, const PaddedMap& m, Workspace& ws) : k_(k), m_(m), ws_(ws) {
    ws_.hmax.resize(static_cast<std::size_t>(3) * m_.w);
    // at most one candidate per pixel
    if (ws_.cand.size() < static_cast<std::size_t>(m_.h) * m_.w) {
      ws_.cand.resize(static_cast<std::size_t>(m_.h) * m_.w);
    }
    ws_.ncand = 0;
    row_max3(-1);  // the top border row: all -1
  }
  /// Row y of the map has been written (rows arrive in order 0, 1, ..., h - 1). The scan
  /// lags one row behind (3-maxima of row y - 1, test of row y - 2): reading a row right
  /// after it was stored, at other offsets, would stall on store forwarding.
  void row_ready(int y) {
    if (y >= 1) row_max3(y - 1);
    if (y >= 2) test_row(y - 2);
  }
  /// All rows are in: the last rows, the last one against the bottom border.
  void finish() {
    const int h = m_.h;
    row_max3(h - 1);
    if (h >= 2) test_row(h - 2);
    row_max3(h);
    test_row(h - 1);
  }

 private:
  float* slot(int y) { return ws_.hmax.data() + static_cast<std::size_t>((y + 1) % 3) * m_.w; }
  void row_max3(int y) {  // y in [-1, h]; the border rows are all -1
    k_.max3(m_.row(0) + static_cast<std::ptrdiff_t>(y) * m_.stride, m_.w, slot(y));
  }
  void test_row(int y) {
    ws_.ncand += k_.candidates(m_.row(y), slot(y - 1), slot(y), slot(y + 1), m_.w,
                               (y + 1) * m_.stride + 1, ws_.cand.data() + ws_.ncand);
  }
  const Kernels& k_;
  const PaddedMap& m_;
  Workspace& ws_;
};

/// The factor of N(M, floor) (step 5) from the candidates of a finished CandidateScan of m:
/// N(M) = M * factor (0 for a zero map). Also returns max M.
float normalization_factor(const PaddedMap& m, float floor, const int* cand, int ncand,
                           float* max_out = nullptr) {
  // The global maximum is >= its neighbourhood, so it is among the candidates (and a map
  // without candidates has no positive value).
  const float* p = m.v.data();
  const int st = m.stride;
  float mx = 0.f;
  for (int c = 0; c < ncand; ++c) mx = vmax(p[cand[c]], mx);
  if (max_out != nullptr) *max_out = mx;
  if (!(mx > floor)) return 0.f;
  // A candidate is a local maximum when it exceeds 0.05 max and is > its neighbours before
  // it in raster order (>= all of them it already is).
  const float thr = kLocalMaxFraction * mx;
  double sum = 0.0;  // exact: every term is a multiple of 2^-28 (header, step 5)
  long count = 0;
  for (int c = 0; c < ncand; ++c) {
    const int i = cand[c];
    const float v = p[i];
    if (v > thr && v > p[i - st - 1] && v > p[i - st] && v > p[i - st + 1] && v > p[i - 1]) {
      sum += static_cast<double>(v / mx);
      ++count;
    }
  }
  const double mbar = count > 1 ? (sum - 1.0) / static_cast<double>(count - 1) : 0.0;
  return static_cast<float>((1.0 - mbar) * (1.0 - mbar) / static_cast<double>(mx));
}

/// N(M, floor)'s factor for a map already in a PaddedMap.
float normalization_factor(const Kernels& k, const PaddedMap& m, float floor, Workspace& ws,
                           float* max_out = nullptr) {
  CandidateScan scan(k, m, ws);
  for (int y = 0; y < m.h; ++y) scan.row_ready(y);
  scan.finish();
  return normalization_factor(m, floor, ws.cand.data(), ws.ncand, max_out);
}

// ------------------------------------------------------------------------ centre-surround

/// Bilinear resize of src (hs x ws) to hd x wd (step 4), written to dst, optionally
/// combined with a centre map of the destination size: |centre - up| or |centre + up|.
/// With a scan, dst is the interior of scan's padded map and every finished row is handed
/// to it.
void resize_into(const Kernels& k, Combine mode, const float* src, int hs, int wsrc, int sstride,
                 const float* centre, int cstride, float* dst, int hd, int wd, int dstride,
                 Workspace& ws, CandidateScan* scan) {
  const LinearTable& tx = ws.table(wsrc, wd);
  const LinearTable& ty = ws.table(hs, hd);
  ws.tmp.shape(hs, wd);
  const int* x0 = tx.i0.data();
  const int* x1 = tx.i1.data();
  const float* a0 = tx.w0.data();
  const float* a1 = tx.w1.data();
  for (int y = 0; y < hs; ++y) {
    k.hlerp(src + static_cast<std::ptrdiff_t>(y) * sstride, x0, x1, a0, a1, wd, ws.tmp.row(y));
  }
  for (int y = 0; y < hd; ++y) {
    const float* c =
        centre == nullptr ? nullptr : centre + static_cast<std::ptrdiff_t>(y) * cstride;
    k.lerp(ws.tmp.row(ty.i0[y]), ws.tmp.row(ty.i1[y]), ty.w0[y], ty.w1[y], c, wd, mode,
           dst + static_cast<std::ptrdiff_t>(y) * dstride);
    if (scan != nullptr) scan->row_ready(y);
  }
  if (scan != nullptr) scan->finish();
}

/// W(M) of step 6 on n values.
float weight_of(const float* m, std::size_t n, float tau, float mx) {
  // Four interleaved double sums, the same structure for both, so that p = 1 exactly when
  // every nonzero value is above the threshold.
  double total[4] = {0.0, 0.0, 0.0, 0.0};
  std::size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    for (int j = 0; j < 4; ++j) total[j] += static_cast<double>(m[i + j]);
  }
  for (; i < n; ++i) total[0] += static_cast<double>(m[i]);
  const double sum_all = (total[0] + total[1]) + (total[2] + total[3]);
  if (!(sum_all > 0.0)) return 0.f;
  const float thr = tau * mx;
  double above[4] = {0.0, 0.0, 0.0, 0.0};
  for (i = 0; i + 4 <= n; i += 4) {
    for (int j = 0; j < 4; ++j) above[j] += static_cast<double>(keep(m[i + j] > thr, m[i + j]));
  }
  for (; i < n; ++i) above[0] += static_cast<double>(keep(m[i] > thr, m[i]));
  const double p = ((above[0] + above[1]) + (above[2] + above[3])) / sum_all;
  return p < 1.0 ? static_cast<float>(-std::log(p)) : 0.f;
}

float checked_tau(double tau) {
  if (!(tau >= 0.0 && static_cast<float>(tau) < 1.f)) {
    fail("weight_tau: must be in [0, 1), got " + std::to_string(tau));
  }
  return static_cast<float>(tau);
}

}  // namespace

void saliency(const ConstU8Map& rgb, const ConstFMap& disparity, double weight_tau,
              FMap saliency_out, FMap conspicuity_out, std::array<float, kFeatures>& weights_out) {
  const Eigen::Index H = rgb.rows();
  if (rgb.cols() % 3 != 0) fail("rgb: expected H x 3W interleaved RGB rows");
  const Eigen::Index W = rgb.cols() / 3;
  if (disparity.rows() != H || disparity.cols() != W) {
    fail("disparity: shape (" + std::to_string(disparity.rows()) + ", " +
         std::to_string(disparity.cols()) + ") must be (H, W) of rgb's (" + std::to_string(H) +
         ", " + std::to_string(W) + ", 3)");
  }
  if (H % 4 != 0 || W % 4 != 0 || H < kMinSize || W < kMinSize) {
    fail("rgb: height and width must be multiples of 4 and >= " + std::to_string(kMinSize) +
         ", got " + std::to_string(H) + "x" + std::to_string(W));
  }
  const float tau = checked_tau(weight_tau);
  const int h2 = static_cast<int>(H / 4), w2 = static_cast<int>(W / 4);
  if (saliency_out.rows() != h2 || saliency_out.cols() != w2 ||
      conspicuity_out.rows() != kFeatures * h2 || conspicuity_out.cols() != w2) {
    fail("saliency: output maps must be (H/4, W/4) and (4 H/4, W/4)");
  }
  const Kernels& k = kernels();
  Workspace& ws = workspace();

  // Steps 1-2: features and pyramids.
  const int smax = k.max_rgb_sum(rgb.data(), static_cast<std::size_t>(H * W));
  // D = valid disparity * float(1 / max): [0, 1], the scale of I (as scale_to_unit below).
  const float dmax = max_disparity(disparity.data(), static_cast<std::size_t>(H * W));
  const float dscale = dmax > 0.f ? static_cast<float>(1.0 / static_cast<double>(dmax)) : 0.f;
  level0_to_level1(k, rgb, disparity, smax, dscale, ws);
  for (int l = 2; l < kLevels; ++l) {
    for (int m = 0; m < kLevel0Maps; ++m) pyr_down(k, ws.pyr[m][l - 1], ws.pyr[m][l], ws);
  }

  // Step 3: opponency and orientation per level.
  for (int l = kOutputLevel; l < kLevels; ++l) {
    const int h = ws.pyr[0][l].h, w = ws.pyr[0][l].w;
    ws.rg[l].shape(h, w);
    ws.by[l].shape(h, w);
    k.opponents(ws.pyr[1][l].v.data(), ws.pyr[2][l].v.data(), ws.pyr[3][l].v.data(),
                ws.pyr[4][l].v.data(), h * w, ws.rg[l].v.data(), ws.by[l].v.data());
    orientation_level(k, ws.pyr[0][l], l, ws);
  }

  // Steps 4-5: centre-surround feature maps, N(.), conspicuity maps.
  ws.fm.shape(h2, w2);
  for (PaddedMap& a : ws.acc) {
    a.shape(h2, w2);
    for (int y = 0; y < h2; ++y) std::fill(a.row(y), a.row(y) + w2, 0.f);
  }
  struct Channel {
    const Plane* levels;
    Combine mode;
    int feature;
  };
  const Channel channels[] = {
      {ws.pyr[0], Combine::kDiff, 0}, {ws.rg, Combine::kDiff, 1},
      {ws.by, Combine::kDiff, 1},     {ws.ori[0], Combine::kDiff, 2},
      {ws.ori[1], Combine::kDiff, 2}, {ws.ori[2], Combine::kDiff, 2},
      {ws.ori[3], Combine::kDiff, 2}, {ws.pyr[kDisparityMap], Combine::kDiff, 3},
  };
  const int n_fm = (h2 + 2) * ws.fm.stride;  // axpy runs over the whole padded buffers
  for (const Channel& ch : channels) {
    for (int j = 0; j < kPairs; ++j) {
      const Plane& C = ch.levels[kPairC[j]];
      const Plane& S = ch.levels[kPairS[j]];
      CandidateScan scan(k, ws.fm, ws);
      if (kPairC[j] == kOutputLevel) {
        resize_into(k, ch.mode, S.row(0), S.h, S.w, S.stride, C.row(0), C.stride, ws.fm.row(0), C.h,
                    C.w, ws.fm.stride, ws, &scan);
      } else {
        ws.tmp2.shape(C.h, C.w);
        resize_into(k, ch.mode, S.row(0), S.h, S.w, S.stride, C.row(0), C.stride, ws.tmp2.row(0),
                    C.h, C.w, ws.tmp2.stride, ws, nullptr);
        resize_into(k, Combine::kNone, ws.tmp2.row(0), C.h, C.w, ws.tmp2.stride, nullptr, 0,
                    ws.fm.row(0), h2, w2, ws.fm.stride, ws, &scan);
      }
      const float factor = normalization_factor(ws.fm, kFeatureFloor, ws.cand.data(), ws.ncand);
      // (the borders of acc only grow more negative, which is all N(.) needs of them)
      if (factor > 0.f) k.axpy(ws.acc[ch.feature].v.data(), ws.fm.v.data(), factor, n_fm);
    }
  }

  float cmax[kFeatures];
  for (int f = 0; f < kFeatures; ++f) {
    // Conspicuity maps are only brought to one scale, [0, 1] (seed 2.2: "a normalization
    // step ... to convert all feature maps to the same scale"); how much each counts is
    // the information-theoretic weight's job. Itti's peak-promoting N(.) here would
    // suppress a map with several objects of similar strength, the disparity map first.
    float amax = 0.f;
    (void)normalization_factor(k, ws.acc[f], 0.f, ws, &amax);
    const float factor = amax > 0.f ? static_cast<float>(1.0 / static_cast<double>(amax)) : 0.f;
    cmax[f] = amax * factor;  // = max(acc * factor): rounding is monotone
    for (int y = 0; y < h2; ++y) {
      k.scale(ws.acc[f].row(y), factor, false, w2,
              conspicuity_out.data() + (static_cast<std::ptrdiff_t>(f) * h2 + y) * w2);
    }
  }

  // Step 6: weights and the saliency map.
  const std::size_t n2 = static_cast<std::size_t>(h2) * w2;
  for (int f = 0; f < kFeatures; ++f) {
    weights_out[f] = weight_of(conspicuity_out.data() + f * n2, n2, tau, cmax[f]);
  }
  float* S = saliency_out.data();
  k.weighted_sum(conspicuity_out.data(), weights_out.data(), static_cast<int>(n2), S);
  const float smx = max_of(S, static_cast<int>(n2));
  if (smx > 0.f) k.scale(S, smx, true, static_cast<int>(n2), S);
}

void normalize_map(const ConstFMap& m, float floor, FMap out) {
  if (out.rows() != m.rows() || out.cols() != m.cols()) fail("out: must have the shape of map");
  if (!(floor >= 0.f && floor <= FLT_MAX)) fail("floor: must be finite and >= 0");
  if (m.rows() == 0 || m.cols() == 0) return;
  for (Eigen::Index i = 0; i < m.size(); ++i) {
    if (!(m.data()[i] >= 0.f && m.data()[i] <= FLT_MAX)) {
      fail("map: values must be finite and >= 0");
    }
  }
  const Kernels& k = kernels();
  PaddedMap p;
  const int h = static_cast<int>(m.rows()), w = static_cast<int>(m.cols());
  p.shape(h, w);
  for (int y = 0; y < h; ++y) {
    std::memcpy(p.row(y), m.data() + static_cast<std::ptrdiff_t>(y) * w,
                sizeof(float) * static_cast<std::size_t>(w));
  }
  const float factor = normalization_factor(k, p, floor, workspace());
  for (int y = 0; y < h; ++y) {
    k.scale(p.row(y), factor, false, w, out.data() + static_cast<std::ptrdiff_t>(y) * w);
  }
}

float feature_weight(const ConstFMap& m, double tau) {
  const float t = checked_tau(tau);
  const std::size_t n = static_cast<std::size_t>(m.size());
  if (n == 0) return 0.f;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(m.data()[i] >= 0.f && m.data()[i] <= FLT_MAX)) {
      fail("map: values must be finite and >= 0");
    }
  }
  return weight_of(m.data(), n, t, max_of(m.data(), static_cast<int>(n)));
}

}  // namespace camproj::saliency
