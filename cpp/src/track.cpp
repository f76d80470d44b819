// Arrow features and pyramidal Lucas-Kanade; the math is documented in camproj/track.hpp.
// Seed §4.3 (arrow difference image, Hough segments ab, ac, ad meeting at a) and §5.3 (KLT).
#include "camproj/track.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "simd.hpp"

namespace camproj::track {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Line {
  Eigen::Vector2d c{0.0, 0.0};    // a point on the line (centroid of its pixels)
  Eigen::Vector2d dir{1.0, 0.0};  // unit direction
  Eigen::Vector2d n{0.0, 1.0};    // unit normal
  double rho = 0.0;               // n . p = rho on the line
};

struct Points {
  std::vector<double> x, y;
};

/// Buffers of arrow_features kept per thread between calls: a call allocates nothing once
/// they have grown to the frame's size (the accumulator is zeroed, not reallocated).
struct ArrowWork {
  Points P;
  std::vector<double> ct, st;
  std::vector<std::int32_t> acc;     // T x R votes
  std::vector<std::int32_t> rowmax;  // per theta row: its largest count
  std::vector<char> dirty;           // rows whose maximum may have dropped
  std::vector<int> cells;            // one pixel's T flat cells
  std::vector<char> alive;
  std::vector<int> band_idx, bin, assigned[3];
  std::vector<double> t;
  std::vector<char> occ;
};

ArrowWork& arrow_work() {
  thread_local ArrowWork w;
  return w;
}

/// The T flat accumulator cells of pixel (x, y): row k, column (int)(x cos + y sin + 0.5 + D)
/// (the sum in that order, as the header states; vectorised, the same IEEE operations).
CAMPROJ_CLONES void pixel_cells(double x, double y, const double* ct, const double* st, int T,
                                int R, double Dd, int* out) {
  for (int k = 0; k < T; ++k) out[k] = k * R + static_cast<int>(x * ct[k] + y * st[k] + 0.5 + Dd);
}

/// Largest value of a[0..n).
CAMPROJ_CLONES std::int32_t max_of(const std::int32_t* a, int n) {
  std::int32_t m = std::numeric_limits<std::int32_t>::min();
  for (int i = 0; i < n; ++i) m = std::max(m, a[i]);
  return m;
}

/// Total least squares over the pixels idx; false when fewer than 2.
bool fit_tls(const Points& P, const std::vector<int>& idx, Line& L) {
  if (idx.size() < 2) return false;
  double sx = 0.0, sy = 0.0;
  for (int i : idx) {
    sx += P.x[i];
    sy += P.y[i];
  }
  const double m = static_cast<double>(idx.size());
  const double mx = sx / m, my = sy / m;
  double sxx = 0.0, syy = 0.0, sxy = 0.0;
  for (int i : idx) {
    const double dx = P.x[i] - mx, dy = P.y[i] - my;
    sxx += dx * dx;
    syy += dy * dy;
    sxy += dx * dy;
  }
  const double phi = 0.5 * std::atan2(2.0 * sxy, sxx - syy);
  L.c = {mx, my};
  L.dir = {std::cos(phi), std::sin(phi)};
  L.n = {-L.dir.y(), L.dir.x()};
  L.rho = L.n.dot(L.c);
  return true;
}

void in_band(const Points& P, const std::vector<char>& alive, const Line& L, double band,
             std::vector<int>& out) {
  out.clear();
  const int N = static_cast<int>(P.x.size());
  for (int i = 0; i < N; ++i) {
    if (alive[i] && std::abs(L.n.x() * P.x[i] + L.n.y() * P.y[i] - L.rho) <= band) {
      out.push_back(i);
    }
  }
}

struct Segment {
  Line line;
  Eigen::Vector2d e0, e1;  // run ends (pixel projections onto the line)
};

/// Least-squares intersection of the lines; false when near-parallel.
bool intersect(const std::array<Line, 3>& lines, Eigen::Vector2d& a) {
  Eigen::Matrix2d M = Eigen::Matrix2d::Zero();
  Eigen::Vector2d r = Eigen::Vector2d::Zero();
  for (const Line& L : lines) {
    M(0, 0) += L.n.x() * L.n.x();
    M(0, 1) += L.n.x() * L.n.y();
    M(1, 1) += L.n.y() * L.n.y();
    r.x() += L.n.x() * L.rho;
    r.y() += L.n.y() * L.rho;
  }
  M(1, 0) = M(0, 1);
  const double tr = M(0, 0) + M(1, 1);
  const double det = M(0, 0) * M(1, 1) - M(0, 1) * M(0, 1);
  const double lmin = 0.5 * (tr - std::sqrt(std::max(tr * tr - 4.0 * det, 0.0)));
  if (!(lmin >= 0.05)) return false;
  a.x() = (M(1, 1) * r.x() - M(0, 1) * r.y()) / det;
  a.y() = (M(0, 0) * r.y() - M(0, 1) * r.x()) / det;
  return true;
}

double cross(const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
  return u.x() * v.y() - u.y() * v.x();
}

ArrowFeatures failed(std::string reason) {
  ArrowFeatures f;
  f.a = f.b = f.c = f.d = Eigen::Vector2d::Constant(kNaN);
  f.ok = false;
  f.reason = std::move(reason);
  return f;
}

}  // namespace

ArrowFeatures arrow_features(const std::uint8_t* diff, int H, int W, const ArrowParams& p) {
  if (H < 1 || W < 1) fail("diff: empty image");
  if (p.threshold < 1 || p.threshold > 255) fail("threshold must be in [1, 255]");
  if (!(p.band > 0.0 && p.band <= 50.0)) fail("band must be in (0, 50]");
  if (p.min_votes < 2) fail("min_votes must be >= 2");
  if (!(p.min_length >= 2.0)) fail("min_length must be >= 2");
  if (p.max_gap < 0) fail("max_gap must be >= 0");
  if (p.theta_bins < 8 || p.theta_bins > 3600) fail("theta_bins must be in [8, 3600]");

  ArrowWork& w = arrow_work();
  // mask pixels, raster order (16 pixels at a time skipped while none reaches thr)
  Points& P = w.P;
  P.x.clear();
  P.y.clear();
  const std::uint8_t thr = static_cast<std::uint8_t>(p.threshold);
  for (int y = 0; y < H; ++y) {
    const std::uint8_t* row = diff + static_cast<std::ptrdiff_t>(y) * W;
    int x = 0;
#if CAMPROJ_SSE2
    const __m128i vt = _mm_set1_epi8(static_cast<char>(thr));
    for (; x + 16 <= W; x += 16) {
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + x));
      // v >= thr  <=>  max(v, thr) == v (unsigned bytes)
      unsigned bits =
          static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(_mm_max_epu8(v, vt), v)));
      while (bits) {
        const int b = __builtin_ctz(bits);
        P.x.push_back(x + b);
        P.y.push_back(y);
        bits &= bits - 1;
      }
    }
#endif
    for (; x < W; ++x) {
      if (row[x] >= thr) {
        P.x.push_back(x);
        P.y.push_back(y);
      }
    }
  }
  const int N = static_cast<int>(P.x.size());
  if (N < 3 * p.min_votes) return failed("too few pixels above the threshold");
  constexpr int kMaxPixels = 200000;
  if (N > kMaxPixels) return failed("too many pixels above the threshold");

  // Hough accumulator, with each theta row's maximum kept: a peak search reads the T row
  // maxima and rescans only the rows where a removal lowered a cell that held its row's
  // maximum (the first maximum in (theta, rho) raster order, as a full scan finds it)
  const int T = p.theta_bins;
  const int D = static_cast<int>(std::ceil(std::hypot(static_cast<double>(W), H)));
  const int R = 2 * D + 1;
  const double Dd = D;
  std::vector<double>& ct = w.ct;
  std::vector<double>& st = w.st;
  ct.resize(T);
  st.resize(T);
  for (int k = 0; k < T; ++k) {
    const double th = k * kPi / T;
    ct[k] = std::cos(th);
    st[k] = std::sin(th);
  }
  std::vector<std::int32_t>& acc = w.acc;
  acc.assign(static_cast<std::size_t>(T) * R, 0);
  w.rowmax.resize(T);
  w.dirty.assign(T, 1);
  w.cells.resize(T);
  int* cells = w.cells.data();
  std::int32_t* A = acc.data();
  for (int i = 0; i < N; ++i) {
    // x cos + y sin + 0.5 + D > 0: the truncation is the floor
    pixel_cells(P.x[i], P.y[i], ct.data(), st.data(), T, R, Dd, cells);
    for (int k = 0; k < T; ++k) ++A[cells[k]];
  }
  auto unvote = [&](int i) {
    pixel_cells(P.x[i], P.y[i], ct.data(), st.data(), T, R, Dd, cells);
    for (int k = 0; k < T; ++k) {
      std::int32_t& a = A[cells[k]];
      if (a == w.rowmax[k]) w.dirty[k] = 1;
      --a;
    }
  };
  auto peak = [&]() {
    for (int k = 0; k < T; ++k) {
      if (!w.dirty[k]) continue;
      w.rowmax[k] = max_of(A + static_cast<std::ptrdiff_t>(k) * R, R);
      w.dirty[k] = 0;
    }
    const int k =
        static_cast<int>(std::max_element(w.rowmax.begin(), w.rowmax.end()) - w.rowmax.begin());
    const std::int32_t* row = A + static_cast<std::ptrdiff_t>(k) * R;
    return k * R + static_cast<int>(std::find(row, row + R, w.rowmax[k]) - row);
  };
  std::vector<char>& alive = w.alive;
  alive.assign(N, 1);

  thread_local std::vector<Segment> segs;  // with the workspace: kept between calls
  segs.clear();
  std::vector<int>& band_idx = w.band_idx;
  for (int attempt = 0; attempt < 9 && segs.size() < 3; ++attempt) {
    const int flat = peak();
    if (A[flat] < p.min_votes) break;
    const int k = flat / R;
    Line L;
    L.n = {ct[k], st[k]};
    L.dir = {-st[k], ct[k]};
    L.rho = flat % R - D;
    in_band(P, alive, L, p.band, band_idx);
    for (int r = 0; r < 2; ++r) {
      if (!fit_tls(P, band_idx, L)) break;
      in_band(P, alive, L, p.band, band_idx);
    }
    if (band_idx.empty()) {  // cannot happen for a peak of >= 2 votes; guard the loop
      in_band(P, alive, Line{{0, 0}, {-st[k], ct[k]}, {ct[k], st[k]}, L.rho}, 0.5, band_idx);
      for (int i : band_idx) {
        unvote(i);
        alive[i] = 0;
      }
      continue;
    }
    // longest run of occupied unit bins along the line
    std::vector<double>& t = w.t;
    t.resize(band_idx.size());
    double tmin = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < band_idx.size(); ++j) {
      const int i = band_idx[j];
      t[j] = L.dir.x() * (P.x[i] - L.c.x()) + L.dir.y() * (P.y[i] - L.c.y());
      tmin = std::min(tmin, t[j]);
    }
    std::vector<int>& bin = w.bin;
    bin.resize(band_idx.size());
    int nb = 0;
    for (std::size_t j = 0; j < t.size(); ++j) {
      bin[j] = static_cast<int>(std::floor(t[j] - tmin));
      nb = std::max(nb, bin[j] + 1);
    }
    std::vector<char>& occ = w.occ;
    occ.assign(nb, 0);
    for (int b : bin) occ[b] = 1;
    int best_s = -1, best_e = -1, run_s = -1, last = -1;
    for (int b = 0; b < nb; ++b) {
      if (!occ[b]) continue;
      if (run_s < 0 || b - last - 1 > p.max_gap) {
        if (run_s >= 0 && last - run_s > best_e - best_s) {
          best_s = run_s;
          best_e = last;
        }
        run_s = b;
      }
      last = b;
    }
    if (last - run_s > best_e - best_s) {
      best_s = run_s;
      best_e = last;
    }
    double t0 = std::numeric_limits<double>::infinity(), t1 = -t0;
    for (std::size_t j = 0; j < band_idx.size(); ++j) {
      if (bin[j] < best_s || bin[j] > best_e) continue;
      const int i = band_idx[j];
      unvote(i);
      alive[i] = 0;
      t0 = std::min(t0, t[j]);
      t1 = std::max(t1, t[j]);
    }
    if (best_e - best_s + 1 < p.min_length) continue;
    segs.push_back({L, L.c + t0 * L.dir, L.c + t1 * L.dir});
  }
  if (segs.size() < 3) {
    return failed("found " + std::to_string(segs.size()) + " line segments, need 3");
  }

  std::array<Line, 3> lines = {segs[0].line, segs[1].line, segs[2].line};
  Eigen::Vector2d a;
  if (!intersect(lines, a)) return failed("no intersection: the lines are near-parallel");
  for (const Line& L : lines) {
    if (std::abs(L.n.dot(a) - L.rho) > 3.0 * p.band) {
      return failed("the three lines do not meet at one point");
    }
  }
  Eigen::Vector2d e[3];
  for (int i = 0; i < 3; ++i) {
    const double d0 = (segs[i].e0 - a).norm(), d1 = (segs[i].e1 - a).norm();
    e[i] = d0 > d1 ? segs[i].e0 : segs[i].e1;
    const double near = std::min(d0, d1), far = std::max(d0, d1);
    if (near > 0.35 * far + 2.0 * p.band) {
      return failed("the segments do not meet at their ends");
    }
  }

  // refinement: pixels assigned to their nearest segment [a, e_i], away from the vertex
  double phi_min = kPi, len_min = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    len_min = std::min(len_min, (e[i] - a).norm());
    for (int j = i + 1; j < 3; ++j) {
      const Eigen::Vector2d ui = (e[i] - a).normalized(), uj = (e[j] - a).normalized();
      phi_min = std::min(phi_min, std::acos(std::clamp(ui.dot(uj), -1.0, 1.0)));
    }
  }
  if (!(phi_min > 1e-3)) return failed("two segments overlap");
  const double r_ex = std::min(p.band / std::sin(0.5 * phi_min), 0.4 * len_min);
  std::vector<int>(&assigned)[3] = w.assigned;
  for (auto& v : assigned) v.clear();
  for (int i = 0; i < N; ++i) {
    const double px = P.x[i] - a.x(), py = P.y[i] - a.y();
    if (px * px + py * py < r_ex * r_ex) continue;
    int best = -1;
    double best_d = p.band;
    for (int s = 0; s < 3; ++s) {
      const double ex = e[s].x() - a.x(), ey = e[s].y() - a.y();
      const double l2 = ex * ex + ey * ey;
      const double u = std::clamp((px * ex + py * ey) / l2, 0.0, 1.0);
      const double dx = px - u * ex, dy = py - u * ey;
      const double dist = std::sqrt(dx * dx + dy * dy);
      if (dist <= best_d) {
        best_d = dist;
        best = s;
      }
    }
    if (best >= 0) assigned[best].push_back(i);
  }
  for (int s = 0; s < 3; ++s) {
    if (!fit_tls(P, assigned[s], lines[s])) return failed("a segment lost its pixels");
  }
  if (!intersect(lines, a)) return failed("no intersection: the lines are near-parallel");

  // ends along the refined lines
  Eigen::Vector2d u[3], end[3];
  for (int s = 0; s < 3; ++s) {
    const Line& L = lines[s];
    u[s] = L.dir.dot(e[s] - a) >= 0.0 ? L.dir : Eigen::Vector2d(-L.dir);
    double t_ext = -std::numeric_limits<double>::infinity();
    for (int i : assigned[s]) {
      if (std::abs(L.n.x() * P.x[i] + L.n.y() * P.y[i] - L.rho) > 1.0) continue;
      t_ext = std::max(t_ext, u[s].x() * (P.x[i] - a.x()) + u[s].y() * (P.y[i] - a.y()));
    }
    if (!(t_ext > 0.0)) return failed("a segment has no end");
    int count = 0;
    for (int i : assigned[s]) {
      const double t = u[s].x() * (P.x[i] - a.x()) + u[s].y() * (P.y[i] - a.y());
      if (t >= 0.25 * t_ext && t <= 0.75 * t_ext) ++count;
    }
    const double w = count / (0.5 * t_ext);
    end[s] = a + (t_ext - 0.5 * w) * u[s];
  }

  // labels
  int shaft = 0;
  double best_score = -2.0;
  for (int s = 0; s < 3; ++s) {
    const Eigen::Vector2d bis = u[(s + 1) % 3] + u[(s + 2) % 3];
    const double nb = bis.norm();
    const double score = nb > 0.0 ? u[s].dot(bis) / nb : -1.0;
    if (score > best_score) {
      best_score = score;
      shaft = s;
    }
  }
  ArrowFeatures f;
  f.a = a;
  f.b = end[shaft];
  const Eigen::Vector2d h1 = end[(shaft + 1) % 3], h2 = end[(shaft + 2) % 3];
  const double c1 = cross(f.b - a, h1 - a), c2 = cross(f.b - a, h2 - a);
  if (!(c1 * c2 < 0.0)) return failed("the head segments lie on one side of the shaft");
  f.c = c1 < 0.0 ? h1 : h2;
  f.d = c1 < 0.0 ? h2 : h1;
  f.ok = true;
  return f;
}

// ---------------------------------------------------------------------------------------
// KLT

namespace {

struct Img {
  const std::uint8_t* data;
  int w, h;
  std::ptrdiff_t step;
};

/// BORDER_REFLECT_101 index (cv::borderInterpolate for the offsets pyrDown uses, |i| < 2n).
int reflect101(int i, int n) {
  if (n == 1) return 0;
  i = std::abs(i);
  return i >= n ? 2 * (n - 1) - i : i;
}

// The row kernel below is compiled twice, for AVX2 and for the x86-64 baseline (SSE2), and
// the loader picks one by the CPU (GCC / Clang function multiversioning); elsewhere once.
// (CAMPROJ_CLONES, simd.hpp)

/// One output row of pyrDown from its five source rows r: the vertical sums at the column
/// pairs k in [k0, k1) (columns base + 2k, base + 2k + 1, both inside the row; the others are
/// in ve, vo already), then the n outputs o[j] from ve[j..j+2], vo[j..j+1]. Plain loops that
/// the compiler vectorizes: a pair is read as one 16-bit word (the even column in its
/// low byte on a little-endian machine), so the even and odd columns split without shuffles.
CAMPROJ_CLONES void pyr_row(const std::uint8_t* const* r, int base, int k0, int k1, int n,
                            std::uint16_t* __restrict ve, std::uint16_t* __restrict vo,
                            std::uint8_t* __restrict o) {
  const std::uint8_t* __restrict r0 = r[0] + base;
  const std::uint8_t* __restrict r1 = r[1] + base;
  const std::uint8_t* __restrict r2 = r[2] + base;
  const std::uint8_t* __restrict r3 = r[3] + base;
  const std::uint8_t* __restrict r4 = r[4] + base;
  constexpr bool kLittle = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;
  auto even = [](std::uint16_t w) { return kLittle ? w & 255 : w >> 8; };
  auto odd = [](std::uint16_t w) { return kLittle ? w >> 8 : w & 255; };
  for (int k = k0; k < k1; ++k) {
    std::uint16_t w0, w1, w2, w3, w4;
    std::memcpy(&w0, r0 + 2 * k, 2);
    std::memcpy(&w1, r1 + 2 * k, 2);
    std::memcpy(&w2, r2 + 2 * k, 2);
    std::memcpy(&w3, r3 + 2 * k, 2);
    std::memcpy(&w4, r4 + 2 * k, 2);
    ve[k] =
        static_cast<std::uint16_t>(even(w0) + even(w4) + 4 * (even(w1) + even(w3)) + 6 * even(w2));
    vo[k] = static_cast<std::uint16_t>(odd(w0) + odd(w4) + 4 * (odd(w1) + odd(w3)) + 6 * odd(w2));
  }
  for (int j = 0; j < n; ++j) {  // the sum <= 16 * 16 * 255 + 128 < 2^16
    o[j] = static_cast<std::uint8_t>(
        (ve[j] + ve[j + 2] + 4 * (vo[j] + vo[j + 1]) + 6 * ve[j + 1] + 128) >> 8);
  }
}

/// An image pyramid whose levels >= 1 are computed lazily, in bands of kBand full rows, only
/// where the tracker samples them (and where those bands' sources lie on the level below).
/// Full rows keep the vector loops long; narrower tiles cost more in their ends than their
/// smaller area saves when the points spread over the image (measured on the bench entry:
/// 16 x 16 tiles, and rows grown by 16-column chunks, were both slower than full bands).
/// Each computed pixel is the full-image cv::pyrDown's value: the 5x5 sum is exact in
/// integers (at most 16 * 16 * 255 + 128 < 2^16), so its order (vertical first here,
/// horizontal first in OpenCV) does not matter, and the borders reflect on the whole level.
/// The sums run in 16-bit lanes (cv::pyrDown 4.6 uses 32-bit lanes).
class LazyPyramid {
 public:
  static constexpr int kBand = 8;

  void reset(const std::uint8_t* img, int H, int W, int levels) {
    lv_.resize(levels + 1);
    lv_[0].w = W;
    lv_[0].h = H;
    lv_[0].base = img;
    for (int l = 1; l <= levels; ++l) {
      Level& L = lv_[l];
      L.w = (lv_[l - 1].w + 1) / 2;
      L.h = (lv_[l - 1].h + 1) / 2;
      L.px.resize(static_cast<std::size_t>(L.w) * L.h);
      L.base = L.px.data();
      L.done.assign((L.h + kBand - 1) / kBand, 0);
    }
  }

  Img image(int l) const { return Img{lv_[l].base, lv_[l].w, lv_[l].h, lv_[l].w}; }

  /// Makes the rows [y0, y1] (clamped to the level) of level l valid.
  void ensure(int l, int y0, int y1) {
    if (l == 0) return;
    Level& L = lv_[l];
    // clamped reads of rows outside the level land on its border
    y0 = std::clamp(y0, 0, L.h - 1), y1 = std::clamp(y1, 0, L.h - 1);
    for (int b = y0 / kBand; b <= y1 / kBand; ++b) {
      if (!L.done[b]) {
        band(l, b);
        L.done[b] = 1;
      }
    }
  }

 private:
  struct Level {
    std::vector<std::uint8_t> px;  // w x h, row step w (unused at level 0)
    const std::uint8_t* base = nullptr;
    int w = 0, h = 0;
    std::vector<char> done;  // per band
  };
  std::vector<Level> lv_;
  std::vector<std::uint16_t> ve_, vo_;  // vertical sums at the even / odd source columns

  /// The source index range [lo, hi] that outputs [o0, o1] of a level of size n read.
  static void span(int o0, int o1, int n, int& lo, int& hi) {
    lo = std::max(2 * o0 - 2, 0);
    hi = std::min(2 * o1 + 2, n - 1);
    for (int i : {2 * o0 - 2, 2 * o0 - 1, 2 * o1 + 1, 2 * o1 + 2}) {
      lo = std::min(lo, reflect101(i, n));
      hi = std::max(hi, reflect101(i, n));
    }
  }

  void band(int l, int b) {
    const Level& S = lv_[l - 1];
    Level& L = lv_[l];
    const int ox0 = 0, ox1 = L.w - 1;
    const int oy0 = b * kBand, oy1 = std::min(oy0 + kBand, L.h) - 1;
    int ylo, yhi;
    span(oy0, oy1, S.h, ylo, yhi);
    ensure(l - 1, ylo, yhi);
    // outputs j = 0..n-1 read source columns base + 2 j + t, t = 0..4: the even ones are
    // ve[j], ve[j + 1], ve[j + 2], the odd ones vo[j], vo[j + 1]
    const int n = ox1 - ox0 + 1, base = 2 * ox0 - 2;
    ve_.resize(n + 2);
    vo_.resize(n + 1);
    // pairs k whose both columns base + 2k, base + 2k + 1 lie inside: read without reflection
    const int k0 = base < 0 ? 1 : 0;
    const int k1 = std::min(n + 1, (S.w - 2 - base) / 2 + 1);  // exclusive
    const std::ptrdiff_t sstep = S.w;
    for (int y = oy0; y <= oy1; ++y) {
      const std::uint8_t* r[5];
      for (int t = 0; t < 5; ++t) r[t] = S.base + reflect101(2 * y - 2 + t, S.h) * sstep;
      auto col = [&](int i) {
        const int c = reflect101(i, S.w);
        return static_cast<std::uint16_t>(r[0][c] + 4 * r[1][c] + 6 * r[2][c] + 4 * r[3][c] +
                                          r[4][c]);
      };
      for (int k = 0; k < k0; ++k) {
        ve_[k] = col(base + 2 * k);
        vo_[k] = col(base + 2 * k + 1);
      }
      for (int k = std::max(k1, k0); k < n + 2; ++k) {
        ve_[k] = col(base + 2 * k);
        if (k <= n) vo_[k] = col(base + 2 * k + 1);
      }
      pyr_row(r, base, k0, k1, n, ve_.data(), vo_.data(),
              L.px.data() + static_cast<std::ptrdiff_t>(y) * L.w + ox0);
    }
  }
};

/// Bilinear samples at (x + j, y + i), i, j in [-half, half], clamped to the image;
/// out is (2 half + 1)^2 row-major. The pixels read are made valid in pyr's level l first;
/// scratch holds (2 half + 2)^2 doubles.
void sample(LazyPyramid& pyr, int l, double x, double y, int half, double* out, double* scratch) {
  const Img im = pyr.image(l);
  const double fx0 = std::floor(x), fy0 = std::floor(y);
  const double ax = x - fx0, ay = y - fy0;
  const double w00 = (1.0 - ax) * (1.0 - ay), w01 = ax * (1.0 - ay);
  const double w10 = (1.0 - ax) * ay, w11 = ax * ay;
  const int x0 = static_cast<int>(fx0), y0 = static_cast<int>(fy0);
  const int n = 2 * half + 1;
  pyr.ensure(l, y0 - half, y0 + half + 1);
  if (x0 - half >= 0 && y0 - half >= 0 && x0 + half + 1 < im.w && y0 + half + 1 < im.h) {
    // the (n + 1)^2 pixels read, converted to double once (each is read four times)
    const int nd = n + 1;
    for (int i = 0; i < nd; ++i) {
      const std::uint8_t* r = im.data + (y0 - half + i) * im.step + (x0 - half);
      double* d = scratch + i * nd;
      for (int j = 0; j < nd; ++j) d[j] = r[j];
    }
    for (int i = 0; i < n; ++i) {
      const double* r0 = scratch + i * nd;
      const double* r1 = r0 + nd;
      double* o = out + i * n;
      for (int j = 0; j < n; ++j) {
        o[j] = w00 * r0[j] + w01 * r0[j + 1] + w10 * r1[j] + w11 * r1[j + 1];
      }
    }
    return;
  }
  int xs0[256], xs1[256];
  for (int j = 0; j < n; ++j) {
    xs0[j] = std::clamp(x0 - half + j, 0, im.w - 1);
    xs1[j] = std::clamp(x0 - half + j + 1, 0, im.w - 1);
  }
  for (int i = 0; i < n; ++i) {
    const std::uint8_t* r0 = im.data + std::clamp(y0 - half + i, 0, im.h - 1) * im.step;
    const std::uint8_t* r1 = im.data + std::clamp(y0 - half + i + 1, 0, im.h - 1) * im.step;
    double* o = out + i * n;
    for (int j = 0; j < n; ++j) {
      o[j] = w00 * r0[xs0[j]] + w01 * r0[xs1[j]] + w10 * r1[xs0[j]] + w11 * r1[xs1[j]];
    }
  }
}

/// Sums over k < m in four interleaved partial sums (k mod 4), added pairwise at the end:
/// one running sum would bind the loop to the latency of an addition. term(k, s) adds
/// element k's terms to the partial sums s (one array per quantity).
template <int Q, class Term>
void sum4(int m, double (&total)[Q], Term term) {
  double s[Q][4] = {};
  int k = 0;
  for (; k + 4 <= m; k += 4) {
    for (int u = 0; u < 4; ++u) term(k + u, s, u);
  }
  for (; k < m; ++k) term(k, s, 0);
  for (int q = 0; q < Q; ++q) total[q] = (s[q][0] + s[q][1]) + (s[q][2] + s[q][3]);
}

/// The per-thread buffers of klt_track, kept between calls (no allocation per call once
/// they have grown to the image and window sizes).
struct KltWork {
  LazyPyramid prev, next;
  std::vector<double> E, A, Ix, Iy, B, S;
};

/// The tracking of klt_track, point by point (see the header), on the pyramids in w.
void track_points(KltWork& w, const double* points, int n, const KltParams& p, double* out,
                  bool* status, double* error) {
  const int h = p.window / 2, nw = p.window, ne = nw + 2, m = nw * nw;
  const double area = static_cast<double>(nw) * nw;
  w.E.resize(ne * ne);
  w.A.resize(m);
  w.Ix.resize(m);
  w.Iy.resize(m);
  w.B.resize(m);
  w.S.resize((ne + 1) * (ne + 1));
  double *E = w.E.data(), *A = w.A.data(), *Ix = w.Ix.data(), *Iy = w.Iy.data(), *B = w.B.data(),
         *S = w.S.data();
  const double eps2 = p.epsilon * p.epsilon;
  const Img im0 = w.prev.image(0);
  const double reach = std::ldexp(static_cast<double>(std::max(im0.w, im0.h)) + nw + 4, p.levels);

  for (int q = 0; q < n; ++q) {
    const double px = points[2 * q], py = points[2 * q + 1];
    status[q] = false;
    error[q] = kNaN;
    out[2 * q] = px;
    out[2 * q + 1] = py;
    if (!std::isfinite(px) || !std::isfinite(py)) continue;
    // A point farther out than this is lost at the coarsest level anyway (its window there
    // reads only the replicated border: a zero gradient, det G = 0). Stopping here keeps
    // the sampler's int casts in range for any finite input (1e300 included).
    if (!(std::abs(px) <= reach && std::abs(py) <= reach)) continue;
    double gx = 0.0, gy = 0.0;
    bool lost = false;
    for (int l = p.levels; l >= 0 && !lost; --l) {
      const Img ip = w.prev.image(l);
      const double s = std::ldexp(1.0, -l);
      const double Px = px * s, Py = py * s;
      sample(w.prev, l, Px, Py, h + 1, E, S);
      for (int i = 0; i < nw; ++i) {
        for (int j = 0; j < nw; ++j) {
          const int k = i * nw + j;
          const double* e = E + (i + 1) * ne + (j + 1);
          A[k] = e[0];
          Ix[k] = 0.5 * (e[1] - e[-1]);
          Iy[k] = 0.5 * (e[ne] - e[-ne]);
        }
      }
      double G[3];
      sum4(m, G, [&](int k, double(&a)[3][4], int u) {
        a[0][u] += Ix[k] * Ix[k];
        a[1][u] += Ix[k] * Iy[k];
        a[2][u] += Iy[k] * Iy[k];
      });
      const double gxx = G[0], gxy = G[1], gyy = G[2];
      const double tr = gxx + gyy, det = gxx * gyy - gxy * gxy;
      const double lmin = 0.5 * (tr - std::sqrt(std::max(tr * tr - 4.0 * det, 0.0)));
      double vx = 0.0, vy = 0.0;
      auto outside = [&](double x, double y) {
        return !(x >= 0.0 && y >= 0.0 && x <= ip.w - 1.0 && y <= ip.h - 1.0);
      };
      if (!(lmin / area >= p.min_eigen) || !(det > 0.0)) {
        lost = true;
      } else {
        for (int it = 0; it < p.iterations; ++it) {
          const double qx = Px + gx + vx, qy = Py + gy + vy;
          if (outside(qx, qy)) {
            lost = true;
            break;
          }
          sample(w.next, l, qx, qy, h, B, S);
          double b[2];
          sum4(m, b, [&](int k, double(&a)[2][4], int u) {
            const double dk = A[k] - B[k];
            a[0][u] += dk * Ix[k];
            a[1][u] += dk * Iy[k];
          });
          const double ex = (gyy * b[0] - gxy * b[1]) / det;
          const double ey = (gxx * b[1] - gxy * b[0]) / det;
          vx += ex;
          vy += ey;
          if (ex * ex + ey * ey < eps2) break;
        }
        if (!lost && outside(Px + gx + vx, Py + gy + vy)) lost = true;
      }
      if (lost || l == 0) {
        out[2 * q] = (Px + gx + vx) / s;
        out[2 * q + 1] = (Py + gy + vy) / s;
        if (!lost) {
          sample(w.next, l, Px + gx + vx, Py + gy + vy, h, B, S);
          double sad[1];
          sum4(m, sad, [&](int k, double(&a)[1][4], int u) { a[0][u] += std::abs(A[k] - B[k]); });
          error[q] = sad[0] / area;
          status[q] = true;
        }
      } else {
        gx = 2.0 * (gx + vx);
        gy = 2.0 * (gy + vy);
      }
    }
  }
}

}  // namespace

void klt_track(const std::uint8_t* prev, const std::uint8_t* next, int H, int W,
               const double* points, int n, const KltParams& p, double* out, bool* status,
               double* error) {
  if (H < 1 || W < 1) fail("prev: empty image");
  if (p.window < 3 || p.window % 2 == 0 || p.window > 127) {
    fail("window must be odd, in [3, 127]");
  }
  if (p.levels < 0 || p.levels > 10) fail("levels must be in [0, 10]");
  if (p.iterations < 1 || p.iterations > 1000) fail("iterations must be in [1, 1000]");
  if (!(p.epsilon > 0.0)) fail("epsilon must be > 0");
  if (!(p.min_eigen >= 0.0)) fail("min_eigen must be >= 0");
  if (n == 0) return;

  thread_local KltWork w;
  w.prev.reset(prev, H, W, p.levels);
  w.next.reset(next, H, W, p.levels);

  track_points(w, points, n, p, out, status, error);
}

}  // namespace camproj::track
