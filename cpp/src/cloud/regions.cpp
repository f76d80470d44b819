// Point-cloud kernels, step 2: segment_regions (the salient regions of the
// background-removed disparity map, 8-connected components larger than a threshold).
// Seed §3.3; the math is documented step by step in camproj/cloud.hpp.
#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "cloud/internal.hpp"
#include "simd.hpp"

namespace camproj::cloud {

// ---------------------------------------------------------------------------------------
// 2. segment_regions

namespace {

/// Calls f(&lab[r, c], r, c, l) for every nonzero label l = lab[r, c] of the rows x cols
/// image at lab (row stride `stride` elements), in raster order; visits only the rows
/// flagged in row_on and skips zeros eight at a time.
template <class F>
void for_labelled(std::int32_t* lab, Eigen::Index rows, Eigen::Index cols, Eigen::Index stride,
                  const std::vector<std::uint8_t>& row_on, F&& f) {
  for (Eigen::Index r = 0; r < rows; ++r) {
    if (!row_on[static_cast<std::size_t>(r)]) continue;
    std::int32_t* row = lab + r * stride;
    Eigen::Index c = 0;
#if CAMPROJ_SSE2
    for (; c + 8 <= cols; c += 8) {
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + c));
      const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + c + 4));
      const __m128i zero = _mm_setzero_si128();
      unsigned bits = static_cast<unsigned>(
          (~_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(a, zero))) & 0xF) |
          ((~_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(b, zero))) & 0xF) << 4));
      for (Eigen::Index j = c; bits != 0; ++j, bits >>= 1) {
        if (bits & 1u) f(row + j, r, j, row[j]);
      }
    }
#endif
    for (; c < cols; ++c) {
      if (row[c] != 0) f(row + c, r, c, row[c]);
    }
  }
}

}  // namespace

int segment_regions(const ConstU8Map& saliency_mask, const ConstFMap& disparity, int min_area_px,
                    I32Map labels) {
  const Eigen::Index h = saliency_mask.rows(), w = saliency_mask.cols();
  const Eigen::Index H = disparity.rows(), W = disparity.cols();
  if (h < 1 || w < 1) fail("saliency_mask: must not be empty");
  if (H < 1 || W < 1) fail("disparity: must not be empty");
  if (H % h != 0 || W % w != 0 || H / h != W / w) {
    fail("saliency_mask: (h, w) must divide disparity's (H, W) by one integer factor k");
  }
  if (labels.rows() != H || labels.cols() != W) fail("labels: must have disparity's shape");
  if (min_area_px < 0) fail("min_area_px: must be >= 0");
  if (H > std::numeric_limits<int>::max() / W) fail("disparity: too large");
  const Eigen::Index k = H / h;
  std::int32_t* out = labels.data();

  // The region pixels lie inside the bounding box of the saliency mask: label only that
  // window (rows v0..v1, columns u0..u1 of the full image) and zero the rest.
  Eigen::Index r0 = h, r1 = 0, c0 = w, c1 = 0;
  for (Eigen::Index r = 0; r < h; ++r) {
    const std::uint8_t* s = saliency_mask.data() + r * w;
    for (Eigen::Index c = 0; c < w; ++c) {
      if (s[c] != 0) {
        r0 = std::min(r0, r);
        r1 = r + 1;
        c0 = std::min(c0, c);
        c1 = std::max(c1, c + 1);
      }
    }
  }
  if (r1 == 0) {  // empty saliency mask
    std::fill(out, out + H * W, 0);
    return 0;
  }
  const Eigen::Index v0 = r0 * k, v1 = r1 * k, u0 = c0 * k, u1 = c1 * k;
  const Eigen::Index rows = v1 - v0, cols = u1 - u0;
  std::fill(out, out + v0 * W, 0);
  std::fill(out + v1 * W, out + H * W, 0);
  for (Eigen::Index v = v0; v < v1; ++v) {
    std::fill(out + v * W, out + v * W + u0, 0);
    std::fill(out + v * W + u1, out + (v + 1) * W, 0);
  }

  // Region pixels of the window: the saliency mask upsampled (nearest) and a positive
  // disparity. Rows whose upsampled mask is empty are flagged and skipped after the
  // labelling. The mask lives in a per-thread scratch buffer kept between calls: a fresh
  // 300 kB allocation per frame costs page faults (and an munmap) worth more than its
  // filling.
  thread_local std::vector<std::uint8_t> scratch;
  scratch.resize(static_cast<std::size_t>(rows * cols));
  cv::Mat mask(static_cast<int>(rows), static_cast<int>(cols), CV_8U, scratch.data());
  std::vector<std::uint8_t> up(static_cast<std::size_t>(cols));
  std::vector<std::uint8_t> row_on(static_cast<std::size_t>(rows), 0);
  bool up_any = false;
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index v = v0 + r;
    if (v % k == 0) {  // expand saliency row v / k over columns c0..c1 (v0 is a multiple of k)
      const std::uint8_t* s = saliency_mask.data() + (v / k) * w;
      up_any = false;
      for (Eigen::Index c = c0; c < c1; ++c) {
        const std::uint8_t on = s[c] != 0 ? 1 : 0;
        up_any |= on != 0;
        std::fill(up.data() + (c - c0) * k, up.data() + (c - c0 + 1) * k, on);
      }
    }
    std::uint8_t* m = mask.ptr<std::uint8_t>(static_cast<int>(r));
    if (!up_any) {
      std::fill(m, m + cols, std::uint8_t{0});
      continue;
    }
    row_on[static_cast<std::size_t>(r)] = 1;
    const float* dp = disparity.data() + v * W + u0;
    const std::uint8_t* upp = up.data();
    Eigen::Index u = 0;
#if CAMPROJ_SSE2
    const __m128 zero = _mm_setzero_ps();
    for (; u + 16 <= cols; u += 16) {
      const __m128i q0 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u), zero));
      const __m128i q1 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u + 4), zero));
      const __m128i q2 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u + 8), zero));
      const __m128i q3 = _mm_castps_si128(_mm_cmpgt_ps(_mm_loadu_ps(dp + u + 12), zero));
      const __m128i q = _mm_packs_epi16(_mm_packs_epi32(q0, q1), _mm_packs_epi32(q2, q3));
      const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(upp + u));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(m + u), _mm_and_si128(a, q));
    }
#endif
    for (; u < cols; ++u) m[u] = static_cast<std::uint8_t>(upp[u] & (dp[u] > 0.f ? 1 : 0));
  }

  // Labelling straight into the window of the caller's buffer (OpenCV keeps a Mat of the
  // right size and type, and honours its row step).
  std::int32_t* win = out + v0 * W + u0;
  const std::size_t step = static_cast<std::size_t>(W) * sizeof(std::int32_t);
  cv::Mat lab(static_cast<int>(rows), static_cast<int>(cols), CV_32S, win, step);
  const int n_cv = cv::connectedComponents(mask, lab, 8, CV_32S);
  if (lab.data != reinterpret_cast<uchar*>(win)) {  // never expected; stay correct anyway
    lab.copyTo(cv::Mat(static_cast<int>(rows), static_cast<int>(cols), CV_32S, win, step));
  }

  // Areas and first pixels (raster order of the window = raster order of the image) of
  // OpenCV's components.
  const std::size_t nc = static_cast<std::size_t>(std::max(n_cv, 1));
  std::vector<std::int64_t> area(nc, 0), first(nc, -1);
  for_labelled(win, rows, cols, W, row_on,
               [&](std::int32_t*, Eigen::Index r, Eigen::Index c, std::int32_t l) {
                 if (area[static_cast<std::size_t>(l)]++ == 0) {
                   first[static_cast<std::size_t>(l)] = r * cols + c;
                 }
               });
  std::vector<std::pair<std::int64_t, std::int32_t>> kept;  // (first pixel, OpenCV label)
  for (std::size_t l = 1; l < nc; ++l) {
    if (area[l] > 0 && area[l] >= min_area_px) {
      kept.emplace_back(first[l], static_cast<std::int32_t>(l));
    }
  }
  std::sort(kept.begin(), kept.end());
  std::vector<std::int32_t> lut(nc, 0);
  for (std::size_t i = 0; i < kept.size(); ++i) {
    lut[static_cast<std::size_t>(kept[i].second)] = static_cast<std::int32_t>(i + 1);
  }
  const std::int32_t* lp = lut.data();
  for_labelled(win, rows, cols, W, row_on,
               [&](std::int32_t* px, Eigen::Index, Eigen::Index, std::int32_t l) { *px = lp[l]; });
  return static_cast<int>(kept.size());
}

}  // namespace camproj::cloud
