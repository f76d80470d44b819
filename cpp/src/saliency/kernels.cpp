// Saliency row kernels and their ISA dispatch (Itti et al. 1998 + seed §3.3's disparity
// feature; the math is in camproj/saliency.hpp, steps 1-6).
//
// Every float expression is evaluated in the order the header (and the numpy twin) writes
// it. The row kernels exist twice, for the baseline ISA (SSE2 on x86-64) and, chosen once at
// run time, for AVX2 (without FMA): the same IEEE operations on 4 or 8 lanes, so both give
// the same bits. CAMPROJ_SALIENCY_ISA=baseline in the environment forces the baseline ones.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include "saliency/internal.hpp"
#include "simd.hpp"

namespace camproj::saliency::detail {

using namespace camproj::simd;  // lanes (simd.hpp): float / F4, bool / M4

namespace {

// ------------------------------------------------------------------------------------ lanes

#if CAMPROJ_SSE2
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
#if CAMPROJ_SSE2
  const F4 smax4(smax), dscale4(dscale);
  for (; x + 4 <= W; x += 4) {
    F4 fr, fg, fb, I, R, G, B, Y;
    load_rgb4(px + 3 * x, fr, fg, fb);
    colour_features(fr, fg, fb, smax4, I, R, G, B, Y);
    store(out[0] + x, I);
    store(out[1] + x, R);
    store(out[2] + x, G);
    store(out[3] + x, B);
    store(out[4] + x, Y);
    store(out[kDisparityMap] + x, disparity_value(load(d + x)) * dscale4);
  }
#endif
  features_tail(px, d, x, W, smax, dscale, out);
}

/// Horizontal half of pyrDown on a reflect-padded row p (p[j] = src[j - 2]), wd outputs;
/// p holds 2 wd + 4 floats (the last one may be read, never used).
void pyr_row_base(const float* p, int wd, float* out) {
  int x = 0;
#if CAMPROJ_SSE2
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
#if CAMPROJ_SSE2
  const F4 zero(0.f);
  for (; x + 4 <= w; x += 4) {
    const F4 v = load(r + x);
    const F4 m3 = vmax(vmax(load(h0 + x), load(h1 + x)), load(h2 + x));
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
#if CAMPROJ_SSE2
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

#if CAMPROJ_AVX2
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

// One wrapper per ISA around each plain-loop body.
#define CAMPROJ_SALIENCY_KERNEL(NAME, PARAMS, ARGS) \
  void NAME##_base PARAMS { NAME##_body ARGS; }     \
  CAMPROJ_SALIENCY_KERNEL_AVX2(NAME, PARAMS, ARGS)
#if CAMPROJ_AVX2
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

#if CAMPROJ_AVX2
constexpr Kernels kAvx2Kernels = {
    max_rgb_sum_avx2, features_row_avx2, pyr_row_avx2,      pyr_col_avx2,    fir9_avx2,
    lerp_avx2,        hlerp_avx2,        max3_avx2,         candidates_avx2, axpy_avx2,
    opponents_avx2,   diagonals_avx2,    weighted_sum_avx2, scale_avx2,
};
#endif

}  // namespace

/// Maximum of n non-negative, non-NaN floats (0 for n = 0).
float max_of(const float* p, int n) {
  float m = 0.f;
  int i = 0;
#if CAMPROJ_SSE2
  F4 m0(0.f), m1(0.f);  // two chains: maxps has a 4-cycle latency
  for (; i + 8 <= n; i += 8) {
    m0 = vmax(load(p + i), m0);
    m1 = vmax(load(p + i + 4), m1);
  }
  float t[4];
  store(t, vmax(m0, m1));
  m = vmax(vmax(t[0], t[1]), vmax(t[2], t[3]));
#endif
  for (; i < n; ++i) m = vmax(p[i], m);
  return m;
}

/// max of disparity_value over n values (0 when none is valid): D's scale (step 1).
float max_disparity(const float* d, std::size_t n) {
  float m = 0.f;
  std::size_t i = 0;
#if CAMPROJ_SSE2
  F4 m0(0.f), m1(0.f);  // two chains, as in max_of
  for (; i + 8 <= n; i += 8) {
    m0 = vmax(disparity_value(load(d + i)), m0);
    m1 = vmax(disparity_value(load(d + i + 4)), m1);
  }
  float t[4];
  store(t, vmax(m0, m1));
  m = vmax(vmax(t[0], t[1]), vmax(t[2], t[3]));
#endif
  for (; i < n; ++i) m = vmax(disparity_value(d[i]), m);
  return m;
}

/// The kernels for this CPU: AVX2 where the CPU (and OS) support it, unless
/// CAMPROJ_SALIENCY_ISA=baseline.
const Kernels& kernels() {
  static const Kernels* chosen = [] {
    const char* isa = std::getenv("CAMPROJ_SALIENCY_ISA");
    const bool baseline = isa != nullptr && std::string(isa) == "baseline";
#if CAMPROJ_AVX2
    if (!baseline && __builtin_cpu_supports("avx2")) return &kAvx2Kernels;
#else
    (void)baseline;
#endif
    return &kBaseKernels;
  }();
  return *chosen;
}

}  // namespace camproj::saliency::detail
