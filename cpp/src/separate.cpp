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

namespace camproj::separate {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw std::invalid_argument(msg); }

/// One labelled pixel with a valid depth: its raster index, label and grid cell.
struct Sample {
  std::int64_t index;
  std::int32_t label;
  std::int64_t i, j;
};

struct Box {
  std::int64_t i0 = std::numeric_limits<std::int64_t>::max(), i1 = 0;
  std::int64_t j0 = std::numeric_limits<std::int64_t>::max(), j1 = 0;
  std::size_t first = 0, count = 0;  // its samples: samples[first .. first + count)
};

}  // namespace

int separate_regions(const ConstFMap& depth_m, const Eigen::Matrix3d& K,
                     const Eigen::Vector4d& plane, const ConstI32Map& labels, int n,
                     const SeparateParams& params, I32Map out) {
  const Eigen::Index H = depth_m.rows(), W = depth_m.cols();
  if (labels.rows() != H || labels.cols() != W) fail("labels: must have depth_m's shape");
  if (out.rows() != H || out.cols() != W) fail("out: must have depth_m's shape");
  if (n < 0) fail("n: must be >= 0");
  if (!(std::isfinite(params.cell_m) && params.cell_m > 0.0)) {
    fail("cell_m: must be finite and > 0");
  }
  if (params.min_cell_points < 1) fail("min_cell_points: must be >= 1");
  if (params.min_points < 0) fail("min_points: must be >= 0");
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
      const auto i = static_cast<std::int64_t>(std::floor(s / cell));
      const auto j = static_cast<std::int64_t>(std::floor(t / cell));
      samples.push_back({v * W + u, l, i, j});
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
    const int nc = cv::connectedComponents(grid, comp, 8, CV_32S);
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

  // Kept clusters numbered by first pixel; write the output.
  std::vector<std::pair<std::int64_t, std::int64_t>> kept;  // (first pixel, cluster)
  for (std::size_t g = 0; g < size.size(); ++g) {
    if (size[g] > 0 && size[g] >= params.min_points) {
      kept.emplace_back(first[g], static_cast<std::int64_t>(g));
    }
  }
  std::sort(kept.begin(), kept.end());
  std::vector<std::int32_t> lut(size.size(), 0);
  for (std::size_t q = 0; q < kept.size(); ++q) {
    lut[static_cast<std::size_t>(kept[q].second)] = static_cast<std::int32_t>(q + 1);
  }
  std::fill(out.data(), out.data() + H * W, 0);
  for (std::size_t s = 0; s < samples.size(); ++s) {
    if (cluster[s] >= 0) out.data()[samples[s].index] = lut[static_cast<std::size_t>(cluster[s])];
  }
  return static_cast<int>(kept.size());
}

}  // namespace camproj::separate
