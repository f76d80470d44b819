// Private to the core: what the saliency sources (cpp/src/saliency/*.cpp) share. The model
// is documented step by step in camproj/saliency.hpp; the layout of the work in
// saliency/saliency.cpp.
//
//   kernels.cpp    the row kernels (plain loops compiled for the baseline ISA and for AVX2,
//                  SSE2 lanes where the compiler does not vectorise) and their run-time
//                  dispatch (kernels()).
//   pyramid.cpp    steps 1-3: level-0 features, the Gaussian pyramids, opponency and the
//                  Gabor orientation maps.
//   normalize.cpp  steps 4-6: centre-surround resizes, N(.) and the weight W(M).
//   saliency.cpp   the entry points of camproj/saliency.hpp, the per-thread workspace.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <deque>
#include <stdexcept>
#include <string>
#include <vector>

#include "camproj/saliency.hpp"

namespace camproj::saliency::detail {

constexpr int kLevel0Maps = 6;    // I, R, G, B, Y and the disparity D
constexpr int kDisparityMap = 5;  // the index of D among them
constexpr int kTaps = 2 * kGaborRadius + 1;
constexpr int kOrientations = 4;
constexpr int kPairs = 6;
constexpr int kPairC[kPairs] = {2, 2, 3, 3, 4, 4};
constexpr int kPairS[kPairs] = {5, 6, 6, 7, 7, 8};
constexpr float kInv765 = static_cast<float>(1.0 / 765.0);  // I = s * kInv765 (step 1)

inline void fail(const std::string& msg) { throw std::invalid_argument(msg); }

/// OpenCV's BORDER_REFLECT_101 for any index and any length n >= 1.
inline int reflect101(int i, int n) {
  if (n == 1) return 0;
  const int period = 2 * n - 2;
  i %= period;
  if (i < 0) i += period;
  return i >= n ? period - i : i;
}

// ------------------------------------------------------------------------------ row kernels

enum class Combine { kNone, kDiff, kSum };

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

/// The kernels for this CPU: AVX2 where the CPU (and OS) support it, unless
/// CAMPROJ_SALIENCY_ISA=baseline (kernels.cpp).
const Kernels& kernels();

/// Maximum of n non-negative, non-NaN floats (0 for n = 0).
float max_of(const float* p, int n);

/// max of the valid disparities (FLT_MIN <= d <= kMaxDisparity) of n values, 0 when none
/// is valid: D's scale (step 1).
float max_disparity(const float* d, std::size_t n);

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

/// This thread's workspace, reused from call to call (saliency.cpp).
Workspace& workspace();

/// p[j] = src[reflect101(j - pad)] for j in [0, n): the row src (length w) padded on both
/// sides for a filter; n <= w + 2 pad.
inline void pad_row(const float* src, int w, int pad, int n, float* p) {
  const int interior = std::min(w, n - pad);
  std::memcpy(p + pad, src, sizeof(float) * static_cast<std::size_t>(interior));
  for (int j = 0; j < pad; ++j) p[j] = src[reflect101(j - pad, w)];
  for (int j = pad + w; j < n; ++j) p[j] = src[reflect101(j - pad, w)];
}

// ------------------------------------------------------------------ steps 1-3 (pyramid.cpp)

/// One pyramid step, src -> dst (step 2).
void pyr_down(const Kernels& k, const Plane& src, Plane& dst, Workspace& ws);

/// Level 0 -> level 1 of I, R, G, B, Y and the disparity, steps 1 + 2.
void level0_to_level1(const Kernels& k, const ConstU8Map& rgb, const ConstFMap& disparity, int smax,
                      float dscale, Workspace& ws);

/// The four orientation maps of one intensity level (step 3), into ws.ori[.][level].
void orientation_level(const Kernels& k, const Plane& I, int level, Workspace& ws);

// ---------------------------------------------------------------- steps 4-6 (normalize.cpp)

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
                           float* max_out = nullptr);

/// N(M, floor)'s factor for a map already in a PaddedMap.
float normalization_factor(const Kernels& k, const PaddedMap& m, float floor, Workspace& ws,
                           float* max_out = nullptr);

/// Bilinear resize of src (hs x ws) to hd x wd (step 4), written to dst, optionally
/// combined with a centre map of the destination size: |centre - up| or |centre + up|.
/// With a scan, dst is the interior of scan's padded map and every finished row is handed
/// to it.
void resize_into(const Kernels& k, Combine mode, const float* src, int hs, int wsrc, int sstride,
                 const float* centre, int cstride, float* dst, int hd, int wd, int dstride,
                 Workspace& ws, CandidateScan* scan);

/// W(M) of step 6 on n values (mx = their maximum).
float weight_of(const float* m, std::size_t n, float tau, float mx);

}  // namespace camproj::saliency::detail
