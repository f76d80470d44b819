// Saliency steps 4-6 (camproj/saliency.hpp): the centre-surround differences (bilinear
// resizes), Itti et al.'s normalisation N(.) and the information-theoretic weight W(M) of
// seed §2.2.
//
// N(.) collects its local-maximum candidates (CandidateScan, saliency/internal.hpp) while a
// level-2 feature map is being written, row by row.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "saliency/internal.hpp"
#include "simd.hpp"

namespace camproj::saliency::detail {

using namespace camproj::simd;  // lanes (simd.hpp): float / F4, bool / M4

/// The factor of N(M, floor) (step 5) from the candidates of a finished CandidateScan of m:
/// N(M) = M * factor (0 for a zero map). Also returns max M.
float normalization_factor(const PaddedMap& m, float floor, const int* cand, int ncand,
                           float* max_out) {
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
                           float* max_out) {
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

}  // namespace camproj::saliency::detail
