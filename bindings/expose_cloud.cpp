// Bindings of camproj/cloud.hpp: camproj._core.preprocess_disparity, segment_regions,
// region_points, object_frames.
// Seed §3.2 (table plane π), §3.3 (table and background removal of the disparity map,
// Mᵢᵀπ ≤ 0; histogram maximum; range threshold), §3.4 (Mahalanobis outlier removal with
// threshold T, PCA axes, p_π, x_πi = N_π × (x_i × N_π), Eq. (2) for w, w′ = N_π × w).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "camproj/cloud.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using FArray = py::array_t<float, py::array::c_style>;
using DArray = py::array_t<double, py::array::c_style>;
using I32Array = py::array_t<std::int32_t, py::array::c_style>;
using I64Array = py::array_t<std::int64_t, py::array::c_style>;
using BArray = py::array_t<bool, py::array::c_style>;

Eigen::Matrix3d to_matrix3(const DArray& a) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(a.data());
}

Eigen::Matrix4d to_matrix4(const DArray& a) {
  return Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data());
}

Eigen::Vector4d to_vector4(const DArray& a) { return Eigen::Map<const Eigen::Vector4d>(a.data()); }

/// A (lo, hi) pair of real numbers: TypeError for a non-sequence or a non-number (a string
/// included), ValueError for another length.
std::pair<double, double> range_arg(const py::object& obj, const char* name) {
  if (!py::isinstance<py::sequence>(obj) || py::isinstance<py::str>(obj)) {
    throw py::type_error(std::string(name) + ": expected a (lo, hi) pair of floats");
  }
  const auto seq = py::reinterpret_borrow<py::sequence>(obj);
  if (seq.size() != 2) {
    throw py::value_error(std::string(name) + ": expected a (lo, hi) pair, got " +
                          std::to_string(seq.size()) + " values");
  }
  double v[2];
  for (py::size_t i = 0; i < 2; ++i) {
    const py::object x = seq[i];
    if (py::isinstance<py::str>(x) || py::isinstance<py::bytes>(x) ||
        !py::hasattr(x, "__float__")) {
      throw py::type_error(std::string(name) + ": expected a (lo, hi) pair of floats");
    }
    v[i] = static_cast<double>(py::float_(x));
  }
  return {v[0], v[1]};
}

py::tuple preprocess_disparity(const py::object& depth_o, const py::object& K_o,
                               const py::object& plane_o, const py::object& T_o,
                               double table_margin_m, double max_height_m,
                               const py::object& workspace_x_o, const py::object& workspace_y_o,
                               int histogram_bins) {
  auto depth = require<float>(depth_o, "depth_m", {-1, -1});
  auto K = require<double>(K_o, "K", {3, 3});
  auto plane = require<double>(plane_o, "plane", {4});
  auto T = require<double>(T_o, "T_w_table", {4, 4});
  const auto wx = range_arg(workspace_x_o, "workspace_x_m");
  const auto wy = range_arg(workspace_y_o, "workspace_y_m");
  cloud::PreprocessParams params;
  params.table_margin_m = table_margin_m;
  params.max_height_m = max_height_m;
  params.workspace_x_lo = wx.first;
  params.workspace_x_hi = wx.second;
  params.workspace_y_lo = wy.first;
  params.workspace_y_hi = wy.second;
  params.histogram_bins = histogram_bins;

  const py::ssize_t H = depth.shape(0), W = depth.shape(1);
  FArray raw({H, W}), tab({H, W}), bg({H, W});
  const cloud::ConstFMap depth_m(depth.data(), H, W);
  cloud::FMap raw_m(raw.mutable_data(), H, W), tab_m(tab.mutable_data(), H, W),
      bg_m(bg.mutable_data(), H, W);
  const Eigen::Matrix3d Km = to_matrix3(K);
  const Eigen::Vector4d pl = to_vector4(plane);
  const Eigen::Matrix4d Tm = to_matrix4(T);
  {
    // std::invalid_argument (-> ValueError) may be thrown in here; the GIL is taken back
    // while the exception unwinds.
    py::gil_scoped_release release;
    cloud::preprocess_disparity(depth_m, Km, pl, Tm, params, raw_m, tab_m, bg_m);
  }
  return py::make_tuple(raw, tab, bg);
}

py::tuple segment_regions(const py::object& mask_o, const py::object& disparity_o,
                          int min_area_px) {
  auto mask = require<std::uint8_t>(mask_o, "saliency_mask", {-1, -1});
  auto disp = require<float>(disparity_o, "disparity", {-1, -1});
  const py::ssize_t H = disp.shape(0), W = disp.shape(1);
  I32Array labels({H, W});
  const cloud::ConstU8Map mask_m(mask.data(), mask.shape(0), mask.shape(1));
  const cloud::ConstFMap disp_m(disp.data(), H, W);
  cloud::I32Map labels_m(labels.mutable_data(), H, W);
  int n = 0;
  {
    py::gil_scoped_release release;
    n = cloud::segment_regions(mask_m, disp_m, min_area_px, labels_m);
  }
  return py::make_tuple(labels, n);
}

py::tuple region_points(const py::object& depth_o, const py::object& K_o,
                        const py::object& labels_o, int n) {
  auto depth = require<float>(depth_o, "depth_m", {-1, -1});
  auto K = require<double>(K_o, "K", {3, 3});
  const py::ssize_t H = depth.shape(0), W = depth.shape(1);
  auto labels = require<std::int32_t>(labels_o, "labels", {H, W});
  if (n < 0 || static_cast<py::ssize_t>(n) > H * W) {
    throw py::value_error("n: must be in [0, H * W], got " + std::to_string(n));
  }
  I64Array offsets(static_cast<py::ssize_t>(n) + 1);
  const cloud::ConstFMap depth_m(depth.data(), H, W);
  const cloud::ConstI32Map labels_m(labels.data(), H, W);
  const Eigen::Matrix3d Km = to_matrix3(K);
  cloud::I64Map offsets_m(offsets.mutable_data(), n + 1);
  thread_local cloud::RegionScan scan;  // kept between calls (its capacity)
  {
    py::gil_scoped_release release;
    cloud::scan_region_points(depth_m, Km, labels_m, n, offsets_m, scan);
  }
  const py::ssize_t N = static_cast<py::ssize_t>(offsets.data()[n]);
  FArray points({N, py::ssize_t{3}});
  cloud::PointsMap points_m(points.mutable_data(), N, 3);
  const cloud::ConstI64Map offsets_c(offsets.data(), n + 1);
  {
    py::gil_scoped_release release;
    cloud::fill_region_points(offsets_c, scan, points_m);
  }
  return py::make_tuple(points, offsets);
}

py::dict object_frames(const py::object& points_o, const py::object& offsets_o,
                       const py::object& plane_o, double mahalanobis_T, int min_points) {
  auto points = require<float>(points_o, "points", {-1, 3});
  auto offsets = require<std::int64_t>(offsets_o, "offsets", {-1});
  auto plane = require<double>(plane_o, "plane", {4});
  if (offsets.shape(0) < 1) throw py::value_error("offsets: must have n + 1 >= 1 entries");
  const py::ssize_t n = offsets.shape(0) - 1;
  const py::ssize_t three = 3;
  DArray mean({n, three}), axes({n, three, three}), eig({n, three}), p_pi({n, three}),
      x_pi1({n, three}), x_pi2({n, three}), w({n, three}), w_prime({n, three}), extent({n, three});
  I64Array inliers(n);
  BArray valid(n);
  cloud::ObjectFramesOut out{
      cloud::DMap(mean.mutable_data(), n, 3),   cloud::DMap(axes.mutable_data(), n, 9),
      cloud::DMap(eig.mutable_data(), n, 3),    cloud::DMap(p_pi.mutable_data(), n, 3),
      cloud::DMap(x_pi1.mutable_data(), n, 3),  cloud::DMap(x_pi2.mutable_data(), n, 3),
      cloud::DMap(w.mutable_data(), n, 3),      cloud::DMap(w_prime.mutable_data(), n, 3),
      cloud::DMap(extent.mutable_data(), n, 3), cloud::I64Map(inliers.mutable_data(), n),
      cloud::BMap(valid.mutable_data(), n)};
  const cloud::ConstPointsMap points_m(points.data(), points.shape(0), 3);
  const cloud::ConstI64Map offsets_m(offsets.data(), n + 1);
  const Eigen::Vector4d pl = to_vector4(plane);
  cloud::FrameParams params;
  params.mahalanobis_T = mahalanobis_T;
  params.min_points = min_points;
  {
    py::gil_scoped_release release;
    cloud::object_frames(points_m, offsets_m, pl, params, out);
  }
  py::dict d;
  d["mean"] = mean;
  d["axes"] = axes;
  d["eigenvalues"] = eig;
  d["inliers"] = inliers;
  d["p_pi"] = p_pi;
  d["x_pi1"] = x_pi1;
  d["x_pi2"] = x_pi2;
  d["w"] = w;
  d["w_prime"] = w_prime;
  d["extent_m"] = extent;
  d["valid"] = valid;
  return d;
}

}  // namespace

void expose_cloud(py::module_& m) {
  using namespace pybind11::literals;
  m.def("preprocess_disparity", &preprocess_disparity,
        R"doc(Disparity map of a depth map with the table and the background removed (seed §3.3).

Disparity = 1 / Z (1/m, 0 for holes: a depth 0, negative or non-finite). Table removal
(seed §3.3, Mᵢᵀπ <= 0 with a margin): pixels whose point X has h(X) = N·X + d <=
``table_margin_m`` become 0. Background removal, on the table-removed map: (a) the seed's
histogram maximum: the first fullest of ``histogram_bins`` bins over [min, max] of the
nonzero disparities is the background wall when its upper edge is below the smallest
disparity a point of the workspace box can have (1 / the largest camera z of its 8
corners); then pixels with disparity <= that edge are removed; (b) the seed's "maximum
range / reachable space of the robot": pixels whose point, in the table frame, lies outside
``workspace_x_m`` x ``workspace_y_m`` or higher than ``max_height_m`` are removed. The exact
arithmetic is in cpp/include/camproj/cloud.hpp and camproj.reference.cloud.

Arguments: depth_m (H,W) float32 metres; K (3,3) float64 pinhole; plane (4,) float64
[nx,ny,nz,d], unit normal toward the camera (d > 0); T_w_table (4,4) float64, the table
frame in the camera frame (rigid, z = the normal, origin on the plane).

Returns (disparity_raw, disparity_table_removed, disparity_background_removed), (H,W)
float32. Raises TypeError for a wrong dtype, ValueError for a wrong shape or layout, a bad
K, plane, T_w_table or keyword.)doc",
        "depth_m"_a, "K"_a, "plane"_a, "T_w_table"_a, py::kw_only(), "table_margin_m"_a = 0.01,
        "max_height_m"_a = 0.35, "workspace_x_m"_a = py::make_tuple(-0.30, 0.30),
        "workspace_y_m"_a = py::make_tuple(-0.22, 0.22), "histogram_bins"_a = 128);

  m.def("segment_regions", &segment_regions,
        R"doc(Salient regions of a background-removed disparity map (seed §3.3, "segments ... with
areas larger than a threshold").

saliency_mask (h,w) uint8 (0 / nonzero) is the thresholded saliency at a coarser resolution,
upsampled nearest by the integer k with (H, W) = (k h, k w); disparity (H,W) float32. Region
pixels are mask and disparity > 0; their 8-connected components (OpenCV) with fewer than
``min_area_px`` pixels are dropped, the others numbered 1..n in the raster order of their
first pixel.

Returns (labels (H,W) int32, 0 = none, n). Raises TypeError for a wrong dtype, ValueError
for a wrong shape or layout, sizes that are not one integer factor apart, or
min_area_px < 0.)doc",
        "saliency_mask"_a, "disparity"_a, py::kw_only(), "min_area_px"_a = 150);

  m.def("region_points", &region_points,
        R"doc(Camera-frame points of labelled pixels (seed §3.4, the set O of each object).

X = z ((u - cx) / fx, (v - cy) / fy, 1) for every pixel with a label in 1..n and a valid
depth (finite, > 0), grouped by label 1..n, raster order within a label.

Arguments: depth_m (H,W) float32 metres; K (3,3) float64; labels (H,W) int32 in [0, n];
n >= 0.

Returns (points (N,3) float32, offsets (n+1,) int64): label i's points are
points[offsets[i-1]:offsets[i]]. Raises TypeError for a wrong dtype, ValueError for a wrong
shape or layout, a label outside [0, n] or a bad K.)doc",
        "depth_m"_a, "K"_a, "labels"_a, "n"_a);

  m.def("object_frames", &object_frames,
        R"doc(Object frames F_o and table-plane directions of point-cloud regions (seed §3.4).

Per region (points[offsets[i-1]:offsets[i]]): Mahalanobis outlier removal (keep D_m < T
against the mean and covariance of the region, one pass; the covariance gets a ridge
1e-6 tr/3 + 1e-12 m² so a flat or single-point region stays invertible); PCA of the inliers:
x3 = the eigenvector most aligned with the plane normal N, x1 = the other one with the
larger eigenvalue (signed toward the camera side, x1·(-mean) >= 0), x2 = x3 × x1, x3·N >= 0;
p_π = the inlier mean projected onto the plane; x_πi = N × (x_i × N), normalised and signed
toward the camera; w (Eq. (2)) = whichever x_πi is closer to the in-plane direction from
p_π toward the camera; w' = N × w; extent_m = the inliers' range along x1, x2 and their
largest height above the plane. Rows with fewer than ``min_points`` inliers are invalid and
zero (``inliers`` still holds the count).

Arguments: points (N,3) float32 camera frame; offsets (n+1,) int64, non-decreasing in [0, N];
plane (4,) float64 [nx,ny,nz,d], unit normal toward the camera (d > 0).

Returns a dict: mean, p_pi, x_pi1, x_pi2, w, w_prime, eigenvalues (variances along x1, x2,
x3), extent_m (n,3) float64; axes (n,3,3) float64 with columns x1, x2, x3; inliers (n,)
int64; valid (n,) bool. Raises TypeError for a wrong dtype, ValueError for a wrong shape or
layout, bad offsets, a bad plane or keyword, or a non-finite point.)doc",
        "points"_a, "offsets"_a, "plane"_a, py::kw_only(), "mahalanobis_T"_a = 2.5,
        "min_points"_a = 30);
}

}  // namespace camproj::bindings
