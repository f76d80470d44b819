// Separation of touching objects on a top-down occupancy grid of the table plane; the
// method and its exact arithmetic are documented in camproj/separate.hpp.
#include "camproj/separate.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "camproj/cloud.hpp"
#include "cloud/internal.hpp"

namespace camproj::separate {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

/// One labelled pixel with a valid depth: its raster index, label and grid cell.
struct Sample {
  std::int64_t index;
  std::int32_t label;
  std::int64_t i, j;
  double h;  // height above the table
};

/// Union-find root with path halving.
std::int64_t root(std::vector<std::int64_t>& parent, std::int64_t a) {
  while (parent[static_cast<std::size_t>(a)] != a) {
    parent[static_cast<std::size_t>(a)] =
        parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(a)])];
    a = parent[static_cast<std::size_t>(a)];
  }
  return a;
}

struct Box {
  std::int64_t i0 = std::numeric_limits<std::int64_t>::max(), i1 = 0;
  std::int64_t j0 = std::numeric_limits<std::int64_t>::max(), j1 = 0;
  std::size_t first = 0, count = 0;  // its samples: samples[first .. first + count)
};

/// Splits the components of `comp` (labels 1..nc-1 over the occupied cells of `grid`)
/// that hold two or more cores: the 8-connected components, of at least min_core cells,
/// of the grid eroded by a 3 x 3 square (cells outside the grid count as empty). Each cell
/// of such a component takes the core of its nearest core cell (squared cell distance;
/// ties: the first core cell in raster order). Returns the new label count (labels stay
/// 1..count-1, numbered in the raster order of their first cell, 0 = empty).
int split_bridges(const cv::Mat& grid, cv::Mat& comp, int nc, int min_core) {
  cv::Mat eroded, core;
  cv::erode(grid, eroded, cv::Mat::ones(3, 3, CV_8U), cv::Point(-1, -1), 1, cv::BORDER_CONSTANT,
            cv::Scalar(0));
  const int ne = cv::connectedComponents(eroded, core, 8, CV_32S);
  const int rows = grid.rows, cols = grid.cols;
  const std::size_t cells = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);
  const std::int32_t* cp = comp.ptr<std::int32_t>(0);
  const std::int32_t* ep = core.ptr<std::int32_t>(0);
  std::vector<std::int32_t> core_size(static_cast<std::size_t>(std::max(ne, 1)), 0);
  for (std::size_t c = 0; c < cells; ++c) ++core_size[static_cast<std::size_t>(ep[c])];
  // the big cores of each component, and their cells in raster order
  std::vector<int> cores_in(static_cast<std::size_t>(std::max(nc, 1)), 0);
  std::vector<std::uint8_t> counted(static_cast<std::size_t>(std::max(ne, 1)), 0);
  std::vector<std::size_t> core_cells;
  for (std::size_t c = 0; c < cells; ++c) {
    const std::int32_t e = ep[c];
    if (e == 0 || core_size[static_cast<std::size_t>(e)] < min_core) continue;
    core_cells.push_back(c);
    if (!counted[static_cast<std::size_t>(e)]) {
      counted[static_cast<std::size_t>(e)] = 1;
      ++cores_in[static_cast<std::size_t>(cp[c])];
    }
  }
  // new labels: (component, core) pairs, or the component whole, by first cell
  std::vector<std::int64_t> key(cells, -1);
  for (std::size_t c = 0; c < cells; ++c) {
    const std::int32_t l = cp[c];
    if (l == 0) continue;
    if (cores_in[static_cast<std::size_t>(l)] < 2) {
      key[c] = -2 - l;  // whole
      continue;
    }
    const int r = static_cast<int>(c / static_cast<std::size_t>(cols));
    const int q = static_cast<int>(c % static_cast<std::size_t>(cols));
    std::int64_t best = std::numeric_limits<std::int64_t>::max();
    std::int32_t pick = 0;
    for (const std::size_t k : core_cells) {
      if (cp[k] != l) continue;
      const std::int64_t dr = static_cast<std::int64_t>(k / static_cast<std::size_t>(cols)) - r;
      const std::int64_t dq = static_cast<std::int64_t>(k % static_cast<std::size_t>(cols)) - q;
      const std::int64_t d2 = dr * dr + dq * dq;
      if (d2 < best) {
        best = d2;
        pick = ep[k];
      }
    }
    key[c] = pick;
  }
  std::vector<std::int32_t> whole(static_cast<std::size_t>(std::max(nc, 1)), 0);
  std::vector<std::int32_t> split(static_cast<std::size_t>(std::max(ne, 1)), 0);
  std::int32_t next = 0;
  std::int32_t* out = comp.ptr<std::int32_t>(0);
  for (std::size_t c = 0; c < cells; ++c) {
    if (key[c] == -1) continue;
    std::int32_t& slot = key[c] < 0 ? whole[static_cast<std::size_t>(-2 - key[c])]
                                    : split[static_cast<std::size_t>(key[c])];
    if (slot == 0) slot = ++next;
    out[c] = slot;
  }
  return next + 1;
}

}  // namespace

int separate_regions(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                     const Eigen::Vector4d& plane, const ConstI32Map& labels, int n,
                     const SeparateParams& params, I32Map out) {
  const Eigen::Index H = depth_m.rows(), W = depth_m.cols();
  if (labels.rows() != H || labels.cols() != W) fail("labels: must have depth_m's shape");
  if (out.rows() != H || out.cols() != W) fail("out: must have depth_m's shape");
  if (n < 0) fail("n: must be >= 0");
  if (n > H * W)
    fail("n: must be <= H * W (" + std::to_string(H * W) + "), got " + std::to_string(n));
  if (!(std::isfinite(params.cell_m) && params.cell_m > 0.0)) {
    fail("cell_m: must be finite and > 0");
  }
  if (params.min_cell_points < 1) fail("min_cell_points: must be >= 1");
  if (params.min_core_cells < 0) fail("min_core_cells: must be >= 0");
  if (params.min_points < 0) fail("min_points: must be >= 0");
  if (!std::isfinite(params.merge_height_m)) fail("merge_height_m: must be finite");
  if (!(std::isfinite(params.depth_margin_m) && params.depth_margin_m >= 0.0)) {
    fail("depth_margin_m: must be finite and >= 0");
  }
  const cloud::detail::Pinhole k = cloud::detail::check_pinhole(K);
  cloud::detail::check_plane(plane);
  const std::vector<float> a = cloud::detail::ray_coefficients(W, k.cx, k.fx, 1.0, 0.0);
  const std::vector<float> b = cloud::detail::ray_coefficients(H, k.cy, k.fy, 1.0, 0.0);
  const Eigen::Vector3d nrm = plane.head<3>();
  const Eigen::Vector3d r =
      std::fabs(nrm(0)) < 0.9 ? Eigen::Vector3d(1.0, 0.0, 0.0) : Eigen::Vector3d(0.0, 1.0, 0.0);
  const Eigen::Vector3d c1 = nrm.cross(r);
  const Eigen::Vector3d e1 = c1 / c1.norm();
  const Eigen::Vector3d e2 = nrm.cross(e1);
  const double cell = params.cell_m;

  // Samples in raster order, and each region's cell bounds.
  std::vector<Sample> samples;
  std::vector<Box> box(static_cast<std::size_t>(n) + 1);
  for (Eigen::Index v = 0; v < H; ++v) {
    const std::int32_t* lr = labels.data() + v * W;
    const float* zr = depth_m.data() + v * W;
    for (Eigen::Index u = 0; u < W; ++u) {
      const std::int32_t l = lr[u];
      if (l == 0) continue;
      if (l < 0 || l > n) fail("labels: must lie in [0, n] (n = " + std::to_string(n) + ")");
      const float z = zr[u];
      if (!cloud::detail::valid_depth(z)) continue;
      const double x0 = static_cast<double>(z * a[static_cast<std::size_t>(u)]);
      const double x1 = static_cast<double>(z * b[static_cast<std::size_t>(v)]);
      const double x2 = static_cast<double>(z);
      const double s = x0 * e1(0) + x1 * e1(1) + x2 * e1(2);
      const double t = x0 * e2(0) + x1 * e2(1) + x2 * e2(2);
      // the cell indices fit int64 (and their differences too) for any finite input
      if (!(std::abs(s / cell) < 1e15 && std::abs(t / cell) < 1e15)) {
        fail("cell_m: too small for these points (a cell index beyond 1e15)");
      }
      const auto i = static_cast<std::int64_t>(std::floor(s / cell));
      const auto j = static_cast<std::int64_t>(std::floor(t / cell));
      const double h = x0 * nrm(0) + x1 * nrm(1) + x2 * nrm(2) + plane(3);
      samples.push_back({v * W + u, l, i, j, h});
      Box& bx = box[static_cast<std::size_t>(l)];
      bx.i0 = std::min(bx.i0, i);
      bx.i1 = std::max(bx.i1, i);
      bx.j0 = std::min(bx.j0, j);
      bx.j1 = std::max(bx.j1, j);
      ++bx.count;
    }
  }
  // Group the samples by label (stable: raster order within a label).
  std::size_t acc = 0;
  for (Box& bx : box) {
    bx.first = acc;
    acc += bx.count;
  }
  std::vector<std::size_t> order(samples.size());
  {
    std::vector<std::size_t> fill(box.size());
    for (std::size_t l = 0; l < box.size(); ++l) fill[l] = box[l].first;
    for (std::size_t q = 0; q < samples.size(); ++q) {
      order[fill[static_cast<std::size_t>(samples[q].label)]++] = q;
    }
  }

  // Per region: occupancy grid, its 8-connected components, each sample's cluster (global
  // id, -1 for none), each cluster's pixel count and first pixel.
  std::vector<std::int64_t> cluster(samples.size(), -1);
  std::vector<std::int64_t> size, first;
  cv::Mat grid, comp;
  for (std::size_t l = 1; l < box.size(); ++l) {
    const Box& bx = box[l];
    if (bx.count == 0) continue;
    const std::int64_t gi = bx.i1 - bx.i0 + 1, gj = bx.j1 - bx.j0 + 1;
    if (gi > kMaxGridCells / gj) {
      fail("labels: region " + std::to_string(l) + " spans more than " +
           std::to_string(kMaxGridCells) + " grid cells (cell_m too small?)");
    }
    std::vector<std::int32_t> counts(static_cast<std::size_t>(gi * gj), 0);
    auto cell_of = [&](const Sample& p) {
      return static_cast<std::size_t>((p.i - bx.i0) * gj + (p.j - bx.j0));
    };
    for (std::size_t q = bx.first; q < bx.first + bx.count; ++q)
      ++counts[cell_of(samples[order[q]])];
    grid.create(static_cast<int>(gi), static_cast<int>(gj), CV_8U);
    for (std::int64_t c = 0; c < gi * gj; ++c) {
      grid.data[c] = counts[static_cast<std::size_t>(c)] >= params.min_cell_points ? 1 : 0;
    }
    int nc = cv::connectedComponents(grid, comp, 8, CV_32S);
    if (params.min_core_cells > 0) nc = split_bridges(grid, comp, nc, params.min_core_cells);
    const std::int64_t base = static_cast<std::int64_t>(size.size()) - 1;  // comp 1 -> base + 1
    size.resize(size.size() + static_cast<std::size_t>(std::max(nc - 1, 0)), 0);
    first.resize(size.size(), -1);
    const std::int32_t* cp = comp.ptr<std::int32_t>(0);
    for (std::size_t q = bx.first; q < bx.first + bx.count; ++q) {
      const std::size_t s = order[q];
      const std::int32_t c = cp[cell_of(samples[s])];
      if (c == 0) continue;
      const std::int64_t g = base + c;
      cluster[s] = g;
      if (size[static_cast<std::size_t>(g)]++ == 0)
        first[static_cast<std::size_t>(g)] = samples[s].index;
    }
  }

  // Kept clusters, in the raster order of their first pixel.
  std::vector<std::pair<std::int64_t, std::int64_t>> kept;  // (first pixel, cluster)
  for (std::size_t g = 0; g < size.size(); ++g) {
    if (size[g] > 0 && size[g] >= params.min_points) {
      kept.emplace_back(first[g], static_cast<std::int64_t>(g));
    }
  }
  std::sort(kept.begin(), kept.end());
  const std::size_t m = kept.size();
  std::vector<std::int64_t> rank(size.size(), -1);  // cluster -> index in kept
  for (std::size_t q = 0; q < m; ++q) rank[static_cast<std::size_t>(kept[q].second)] = q;
  std::fill(out.data(), out.data() + H * W, 0);
  for (std::size_t s = 0; s < samples.size(); ++s) {
    if (cluster[s] < 0) continue;
    const std::int64_t q = rank[static_cast<std::size_t>(cluster[s])];
    if (q >= 0) out.data()[samples[s].index] = static_cast<std::int32_t>(q + 1);
  }

  // Merging the pieces of one object that a nearer object cuts in two (see the header).
  std::vector<std::int64_t> parent(m);
  for (std::size_t q = 0; q < m; ++q) parent[q] = static_cast<std::int64_t>(q);
  if (params.merge_height_m >= 0.0 && m > 1) {
    std::vector<double> top(m, -std::numeric_limits<double>::infinity());
    std::vector<std::vector<std::pair<std::int64_t, std::int64_t>>> cells(m);
    for (std::size_t s = 0; s < samples.size(); ++s) {
      if (cluster[s] < 0) continue;
      const std::int64_t q = rank[static_cast<std::size_t>(cluster[s])];
      if (q < 0) continue;
      top[static_cast<std::size_t>(q)] = std::max(top[static_cast<std::size_t>(q)], samples[s].h);
      cells[static_cast<std::size_t>(q)].emplace_back(samples[s].i, samples[s].j);
    }
    for (auto& c : cells) {
      std::sort(c.begin(), c.end());
      c.erase(std::unique(c.begin(), c.end()), c.end());
    }
    const float* depth = depth_m.data();
    const std::int32_t* lab = out.data();
    for (std::size_t qa = 0; qa < m; ++qa) {
      for (std::size_t qb = qa + 1; qb < m; ++qb) {
        if (!(std::fabs(top[qa] - top[qb]) <= params.merge_height_m)) continue;
        // the closest pair of cells (first in (a, b) order on ties)
        std::int64_t best = std::numeric_limits<std::int64_t>::max();
        std::pair<std::int64_t, std::int64_t> ca{0, 0}, cb{0, 0};
        for (const auto& x : cells[qa]) {
          for (const auto& y : cells[qb]) {
            const std::int64_t di = x.first - y.first, dj = x.second - y.second;
            const std::int64_t d2 = di * di + dj * dj;
            if (d2 < best) {
              best = d2;
              ca = x;
              cb = y;
            }
          }
        }
        const double dc = std::sqrt(static_cast<double>(best));
        // at least one sample: pieces whose closest cells touch (D = 1) have no gap on
        // the grid, but the point between them may still lie behind a third object
        const int K = std::max(static_cast<int>(std::ceil(dc)) - 1, 1);
        const double htop = std::min(top[qa], top[qb]);
        int total = 0, hidden = 0, free = 0;
        for (int kk = 1; kk <= K; ++kk) {
          const double f = static_cast<double>(kk) / static_cast<double>(K + 1);
          const double si =
              (static_cast<double>(ca.first) + 0.5) + f * static_cast<double>(cb.first - ca.first);
          const double sj = (static_cast<double>(ca.second) + 0.5) +
                            f * static_cast<double>(cb.second - ca.second);
          for (int lv = 1; lv <= 3; ++lv) {
            const double hh = htop * static_cast<double>(lv) / 4.0;
            const double ps = si * cell, pt = sj * cell, pn = hh - plane(3);
            const double X0 = ps * e1(0) + pt * e2(0) + pn * nrm(0);
            const double X1 = ps * e1(1) + pt * e2(1) + pn * nrm(1);
            const double X2 = ps * e1(2) + pt * e2(2) + pn * nrm(2);
            if (!(X2 > 0.0)) continue;
            const double uf = std::floor(k.fx * X0 / X2 + k.cx + 0.5);
            const double vf = std::floor(k.fy * X1 / X2 + k.cy + 0.5);
            if (!(uf >= 0.0 && uf < static_cast<double>(W) && vf >= 0.0 &&
                  vf < static_cast<double>(H))) {
              continue;
            }
            const std::int64_t px =
                static_cast<std::int64_t>(vf) * W + static_cast<std::int64_t>(uf);
            const float zm = depth[px];
            if (!cloud::detail::valid_depth(zm)) continue;
            ++total;  // a sample with a measured depth: one with none tells nothing
            const double zd = static_cast<double>(zm);
            if (zd > X2 + params.depth_margin_m) {
              ++free;  // the camera sees past this point: the space is empty
            } else if (zd < X2 - params.depth_margin_m) {
              const std::int32_t lo = lab[px];
              if (lo > 0 && static_cast<std::size_t>(lo - 1) != qa &&
                  static_cast<std::size_t>(lo - 1) != qb) {
                ++hidden;  // hidden by a third, nearer object
              }
            }
          }
        }
        if (total > 0 && 2 * hidden >= total && 8 * free <= total) {
          const std::int64_t ra = root(parent, static_cast<std::int64_t>(qa));
          const std::int64_t rb = root(parent, static_cast<std::int64_t>(qb));
          parent[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
        }
      }
    }
  }
  // Final numbering: merged groups in the order of their first pixel (= smallest member).
  std::vector<std::int32_t> lut(m + 1, 0);
  std::int32_t next = 0;
  for (std::size_t q = 0; q < m; ++q) {
    const std::int64_t r = root(parent, static_cast<std::int64_t>(q));
    if (r == static_cast<std::int64_t>(q)) lut[q + 1] = ++next;
  }
  for (std::size_t q = 0; q < m; ++q) {
    lut[q + 1] = lut[static_cast<std::size_t>(root(parent, static_cast<std::int64_t>(q))) + 1];
  }
  std::int32_t* o = out.data();
  for (std::size_t s = 0; s < samples.size(); ++s) {
    const std::int64_t px = samples[s].index;
    o[px] = lut[static_cast<std::size_t>(o[px])];
  }
  return next;
}

}  // namespace camproj::separate
