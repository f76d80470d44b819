// Private to the core (not installed, not under cpp/include/): the SIMD lane helpers and the
// ISA macros every kernel source shares.
//
// Lanes: a kernel's per-pixel arithmetic is written once, as a template over a lane type,
// `float` (one pixel) or, with SSE2, `F4` (four pixels), with masks `bool` or `M4`. Every
// lane operation is a single IEEE single-precision operation (add, sub, mul, div, sqrt,
// compare, and / or / select), so the scalar and the four-lane instantiations give the same
// bits, and so do the numpy twins, which evaluate the same expressions elementwise.
// Contraction into fused multiply-adds is off for the whole core library (CMake sets
// -ffp-contract=off on camproj_core), so no compiler flag can change that.
//
// ISA macros:
//   CAMPROJ_SSE2          1 where SSE2 is the baseline (x86-64), else 0 (scalar fallbacks).
//   CAMPROJ_AVX2          1 where a function can be compiled for AVX2 with a target
//                         attribute and chosen at run time (GCC / Clang on x86), else 0.
//   CAMPROJ_AVX2_TARGET   the attribute that compiles one function for AVX2 (no FMA).
//   CAMPROJ_ALWAYS_INLINE a plain-loop body inlined into each ISA's wrapper.
//   CAMPROJ_CLONES        target_clones("avx2", "default"): one function compiled for both,
//                         the loader picks one by the CPU (GCC / Clang on x86-64).
#pragma once

#include <cmath>

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define CAMPROJ_SSE2 1
#else
#define CAMPROJ_SSE2 0
#endif

#if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__))
#include <immintrin.h>
#define CAMPROJ_AVX2 1
#define CAMPROJ_AVX2_TARGET __attribute__((target("avx2")))
#define CAMPROJ_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define CAMPROJ_AVX2 0
#define CAMPROJ_AVX2_TARGET
#define CAMPROJ_ALWAYS_INLINE inline
#endif

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define CAMPROJ_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define CAMPROJ_CLONES
#endif

namespace camproj::simd {

// ---- one lane: plain float / bool
inline float vmax(float a, float b) { return a > b ? a : b; }
inline float vabs(float a) { return std::fabs(a); }
inline float vsqrt(float a) { return std::sqrt(a); }
inline bool mand(bool a, bool b) { return a && b; }
inline bool mor(bool a, bool b) { return a || b; }
inline bool any(bool m) { return m; }
/// m ? a : b.
inline float sel(bool m, float a, float b) { return m ? a : b; }
/// m ? a : 0.
inline float keep(bool m, float a) { return m ? a : 0.f; }
inline void store(float* p, float a) { *p = a; }

#if CAMPROJ_SSE2
// ---- four lanes with SSE2
struct M4 {
  __m128 v;
};
struct F4 {
  __m128 v;
  F4() = default;
  explicit F4(__m128 x) : v(x) {}
  explicit F4(float x) : v(_mm_set1_ps(x)) {}
};
inline F4 load(const float* p) { return F4(_mm_loadu_ps(p)); }
inline void store(float* p, F4 a) { _mm_storeu_ps(p, a.v); }
inline F4 operator+(F4 a, F4 b) { return F4(_mm_add_ps(a.v, b.v)); }
inline F4 operator-(F4 a, F4 b) { return F4(_mm_sub_ps(a.v, b.v)); }
inline F4 operator*(F4 a, F4 b) { return F4(_mm_mul_ps(a.v, b.v)); }
inline F4 operator/(F4 a, F4 b) { return F4(_mm_div_ps(a.v, b.v)); }
inline F4 operator-(F4 a) { return F4(_mm_xor_ps(a.v, _mm_set1_ps(-0.f))); }
inline M4 operator>(F4 a, F4 b) { return {_mm_cmpgt_ps(a.v, b.v)}; }
inline M4 operator>=(F4 a, F4 b) { return {_mm_cmpge_ps(a.v, b.v)}; }
inline M4 operator<=(F4 a, F4 b) { return {_mm_cmple_ps(a.v, b.v)}; }
inline M4 mand(M4 a, M4 b) { return {_mm_and_ps(a.v, b.v)}; }
inline M4 mor(M4 a, M4 b) { return {_mm_or_ps(a.v, b.v)}; }
inline bool any(M4 m) { return _mm_movemask_ps(m.v) != 0; }
inline F4 sel(M4 m, F4 a, F4 b) {
  return F4(_mm_or_ps(_mm_and_ps(m.v, a.v), _mm_andnot_ps(m.v, b.v)));
}
inline F4 keep(M4 m, F4 a) { return F4(_mm_and_ps(m.v, a.v)); }
// a > b ? a : b, exactly: maxps returns its second operand unless the first is greater.
inline F4 vmax(F4 a, F4 b) { return F4(_mm_max_ps(a.v, b.v)); }
inline F4 vabs(F4 a) { return F4(_mm_andnot_ps(_mm_set1_ps(-0.f), a.v)); }
inline F4 vsqrt(F4 a) { return F4(_mm_sqrt_ps(a.v)); }
#endif

}  // namespace camproj::simd
