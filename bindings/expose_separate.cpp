// Bindings of camproj/separate.hpp: camproj._core.separate_regions (the separation of
// touching objects on a top-down grid of the table plane, between seed §3.3's regions
// and §3.4's object frames).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <string>

#include "camproj/separate.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using I32Array = py::array_t<std::int32_t, py::array::c_style>;

py::tuple separate_regions(const py::object& depth_o, const py::object& K_o,
                           const py::object& plane_o, const py::object& labels_o, int n,
                           double cell_m, int min_cell_points, int min_core_cells, int min_points,
                           double merge_height_m, double depth_margin_m) {
  auto depth = require<float>(depth_o, "depth_m", {-1, -1});
  auto K = require<double>(K_o, "K", {3, 3});
  auto plane = require<double>(plane_o, "plane", {4});
  const py::ssize_t H = depth.shape(0), W = depth.shape(1);
  auto labels = require<std::int32_t>(labels_o, "labels", {H, W});
  const Eigen::Matrix3d Km =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K.data());
  const Eigen::Vector4d pm = Eigen::Map<const Eigen::Vector4d>(plane.data());
  I32Array out({H, W});
  const separate::ConstFMap depth_m(depth.data(), H, W);
  const separate::ConstI32Map labels_m(labels.data(), H, W);
  separate::I32Map out_m(out.mutable_data(), H, W);
  separate::SeparateParams p;
  p.cell_m = cell_m;
  p.min_cell_points = min_cell_points;
  p.min_core_cells = min_core_cells;
  p.min_points = min_points;
  p.merge_height_m = merge_height_m;
  p.depth_margin_m = depth_margin_m;
  int m = 0;
  {
    py::gil_scoped_release release;
    m = separate::separate_regions(depth_m, Km, pm, labels_m, n, p, out_m);
  }
  return py::make_tuple(out, m);
}

}  // namespace

void expose_separate(py::module_& m) {
  m.def("separate_regions", &separate_regions, py::arg("depth_m"), py::arg("K"), py::arg("plane"),
        py::arg("labels"), py::arg("n"), py::kw_only(), py::arg("cell_m") = 0.008,
        py::arg("min_cell_points") = 1, py::arg("min_core_cells") = 6, py::arg("min_points") = 150,
        py::arg("merge_height_m") = 0.015, py::arg("depth_margin_m") = 0.015,
        R"doc(Split each region of ``labels`` (1..n) into the objects it holds: its points'
8-connected clusters on a top-down occupancy grid of the table plane (cells of
``cell_m`` metres, occupied with ``min_cell_points`` points); clusters under
``min_points`` pixels dropped; pieces of one object that a third, nearer object cuts
apart merged (``merge_height_m`` < 0: no merging). Returns (labels (H, W) int32, m), 1..m in the raster
order of each cluster's first pixel. See camproj/separate.hpp.)doc");
}

}  // namespace camproj::bindings
