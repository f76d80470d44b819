// Point-cloud kernels, step 3: scan_region_points / fill_region_points (the camera-frame
// points of each region). Seed §3.4; the math is documented step by step in
// camproj/cloud.hpp.
#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <vector>

#include "cloud/internal.hpp"
#include "simd.hpp"

namespace camproj::cloud {

// ---------------------------------------------------------------------------------------
// 3. region_points

void scan_region_points(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                        const ConstI32Map& labels, int n, I64Map offsets, RegionScan& scan) {
  const Eigen::Index H = depth_m.rows(), W = depth_m.cols();
  if (labels.rows() != H || labels.cols() != W) fail("labels: must have depth_m's shape");
  if (n < 0) fail("n: must be >= 0");
  if (offsets.size() != static_cast<Eigen::Index>(n) + 1) fail("offsets: must have n + 1 entries");
  const Pinhole k = check_pinhole(K);
  const std::vector<float> a = ray_coefficients(W, k.cx, k.fx, 1.0, 0.0);
  const std::vector<float> b = ray_coefficients(H, k.cy, k.fy, 1.0, 0.0);
  std::int64_t* cnt = offsets.data();  // counts in offsets[1..n], then the prefix sum
  std::fill(cnt, cnt + n + 1, 0);
  const std::uint32_t un = static_cast<std::uint32_t>(n);
  // Grown by chunks, written through raw pointers (at most 32 points per step below).
  std::size_t m = 0;
  auto reserve = [&](std::size_t need) {
    if (scan.label.size() < need) {
      const std::size_t size = std::max(need, 2 * scan.label.size());
      scan.label.resize(size);
      scan.xyz.resize(3 * size + 1);
    }
  };
  bool bad = false;
  for (Eigen::Index v = 0; v < H && !bad; ++v) {
    const std::int32_t* row = labels.data() + v * W;
    const float* zr = depth_m.data() + v * W;
    const float bv = b[static_cast<std::size_t>(v)];
    Eigen::Index c = 0;
    while (c < W) {
#if CAMPROJ_SSE2
      if (c + 32 <= W) {  // skip 32 zeros at once
        const __m128i* q = reinterpret_cast<const __m128i*>(row + c);
        const __m128i o = _mm_or_si128(
            _mm_or_si128(_mm_or_si128(_mm_loadu_si128(q), _mm_loadu_si128(q + 1)),
                         _mm_or_si128(_mm_loadu_si128(q + 2), _mm_loadu_si128(q + 3))),
            _mm_or_si128(_mm_or_si128(_mm_loadu_si128(q + 4), _mm_loadu_si128(q + 5)),
                         _mm_or_si128(_mm_loadu_si128(q + 6), _mm_loadu_si128(q + 7))));
        if (_mm_movemask_epi8(_mm_cmpeq_epi32(o, _mm_setzero_si128())) == 0xFFFF) {
          c += 32;
          continue;
        }
      }
#endif
      const Eigen::Index end = std::min(c + 32, W);
      reserve(m + 32 + 1);  // + 1: the overlapping 4-float stores below write one past
      std::int32_t* lo = scan.label.data();
      float* xyz = scan.xyz.data();
#if CAMPROJ_SSE2
      // Four pixels at a time: the common case (one label, all depths valid) in lanes.
      const __m128i vn = _mm_set1_epi32(n), izero = _mm_setzero_si128();
      const __m128 fzero = _mm_setzero_ps(), fmax = _mm_set1_ps(kFloatMax), vb = _mm_set1_ps(bv);
      for (; c + 4 <= end; c += 4) {
        const __m128i L = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + c));
        const __m128i nz = _mm_xor_si128(_mm_cmpeq_epi32(L, izero), _mm_set1_epi32(-1));
        if (_mm_movemask_epi8(nz) == 0) continue;
        const __m128i out_of_range =
            _mm_or_si128(_mm_cmplt_epi32(L, izero), _mm_cmpgt_epi32(L, vn));
        if (_mm_movemask_epi8(out_of_range) != 0) {
          bad = true;
          break;
        }
        const __m128 Z = _mm_loadu_ps(zr + c);
        const __m128 valid = _mm_and_ps(_mm_cmpgt_ps(Z, fzero), _mm_cmple_ps(Z, fmax));
        const int sel = _mm_movemask_ps(_mm_and_ps(valid, _mm_castsi128_ps(nz)));
        const std::int32_t l0 = row[c];
        const bool same = _mm_movemask_epi8(_mm_cmpeq_epi32(L, _mm_set1_epi32(l0))) == 0xFFFF;
        if (sel == 0xF && same) {
          const __m128 X = _mm_mul_ps(Z, _mm_loadu_ps(a.data() + c));
          const __m128 Y = _mm_mul_ps(Z, vb);
          // rows (x_i, y_i, z_i, *) of the transposed lanes, stored overlapping
          const __m128 xy_lo = _mm_unpacklo_ps(X, Y), xy_hi = _mm_unpackhi_ps(X, Y);
          const __m128 zz_lo = _mm_unpacklo_ps(Z, Z), zz_hi = _mm_unpackhi_ps(Z, Z);
          float* o = xyz + 3 * m;
          _mm_storeu_ps(o, _mm_movelh_ps(xy_lo, zz_lo));
          _mm_storeu_ps(o + 3, _mm_movehl_ps(_mm_shuffle_ps(zz_lo, zz_lo, 0xEE), xy_lo));
          _mm_storeu_ps(o + 6, _mm_movelh_ps(xy_hi, zz_hi));
          _mm_storeu_ps(o + 9, _mm_movehl_ps(_mm_shuffle_ps(zz_hi, zz_hi, 0xEE), xy_hi));
          _mm_storeu_si128(reinterpret_cast<__m128i*>(lo + m), L);
          cnt[l0] += 4;
          m += 4;
          continue;
        }
        for (int j = 0; j < 4; ++j) {
          if (!((sel >> j) & 1)) continue;
          const Eigen::Index cj = c + j;
          const std::int32_t l = row[cj];
          const float z = zr[cj];
          ++cnt[l];
          lo[m] = l;
          xyz[3 * m] = z * a[static_cast<std::size_t>(cj)];
          xyz[3 * m + 1] = z * bv;
          xyz[3 * m + 2] = z;
          ++m;
        }
      }
      if (bad) break;
#endif
      for (; c < end; ++c) {
        const std::int32_t l = row[c];
        if (l == 0) continue;
        if (static_cast<std::uint32_t>(l) > un) {
          bad = true;
          break;
        }
        const float z = zr[c];
        if (!valid_depth(z)) continue;
        ++cnt[l];
        lo[m] = l;
        xyz[3 * m] = z * a[static_cast<std::size_t>(c)];
        xyz[3 * m + 1] = z * bv;
        xyz[3 * m + 2] = z;
        ++m;
      }
      if (bad) break;
    }
  }
  if (bad) fail("labels: must lie in [0, n] (n = " + std::to_string(n) + ")");
  scan.count = static_cast<Eigen::Index>(m);
  for (int i = 1; i <= n; ++i) cnt[i] += cnt[i - 1];
}

void fill_region_points(const ConstI64Map& offsets, const RegionScan& scan, PointsMap points) {
  const Eigen::Index n1 = offsets.size();
  const Eigen::Index N = scan.count;
  if (n1 < 1 || offsets(0) != 0 || offsets(n1 - 1) != N || points.rows() != N ||
      static_cast<Eigen::Index>(scan.label.size()) < N) {
    fail("offsets: must start at 0 and end at the number of scanned points");
  }
  std::vector<std::int64_t> cursor(offsets.data(), offsets.data() + n1 - 1);  // cursor[l-1]
  const std::int32_t* lp = scan.label.data();
  const float* xyz = scan.xyz.data();
  float* out = points.data();
  for (Eigen::Index j = 0; j < N;) {  // runs of one label (row segments of a region)
    const std::int32_t l = lp[j];
    Eigen::Index e = j + 1;
    while (e < N && lp[e] == l) ++e;
    if (l < 1 || l >= n1) fail("fill_region_points: a label outside the offsets");
    std::int64_t& c = cursor[static_cast<std::size_t>(l - 1)];
    if (c + (e - j) > offsets(l)) fail("fill_region_points: the offsets disagree with the scan");
    std::copy(xyz + 3 * j, xyz + 3 * e, out + 3 * c);
    c += e - j;
    j = e;
  }
}

}  // namespace camproj::cloud
