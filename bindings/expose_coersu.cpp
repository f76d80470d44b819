// Bindings of camproj/coersu.hpp: camproj._core.coersu_segment, coersu_label_edges,
// coersu_edge_mismatch and coersu_region_moments (seed 002 COERSU, §3.1-3.2, §3.6).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <stdexcept>
#include <string>

#include "camproj/coersu.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using I32Array = py::array_t<std::int32_t, py::array::c_style>;
using U8Array = py::array_t<std::uint8_t, py::array::c_style>;
using DArray = py::array_t<double, py::array::c_style>;

template <typename F>
auto value_errors(F&& f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
}

py::tuple segment(const py::object& rgb_o, int zoom, double sigma_px, double edge_low,
                  double edge_high, double color_tol, int min_area_px, double bg_tol,
                  double sat_gate, int grow_px) {
  auto rgb = require<std::uint8_t>(rgb_o, "rgb", {-1, -1, 3});
  const py::ssize_t H = rgb.shape(0), W = rgb.shape(1);
  coersu::SegmentParams p;
  p.zoom = zoom;
  p.sigma_px = sigma_px;
  p.edge_low = edge_low;
  p.edge_high = edge_high;
  p.color_tol = color_tol;
  p.min_area_px = min_area_px;
  p.bg_tol = bg_tol;
  p.sat_gate = sat_gate;
  p.grow_px = grow_px;
  I32Array labels({H, W});
  U8Array edges({H, W});
  const coersu::ConstU8Map rgb_m(rgb.data(), H, 3 * W);
  coersu::I32Map labels_m(labels.mutable_data(), H, W);
  coersu::U8Map edges_m(edges.mutable_data(), H, W);
  const int n = value_errors([&] {
    py::gil_scoped_release release;
    return coersu::segment(rgb_m, p, labels_m, edges_m);
  });
  return py::make_tuple(labels, n, edges);
}

U8Array label_edges(const py::object& labels_o) {
  auto labels = require<std::int32_t>(labels_o, "labels", {-1, -1});
  const py::ssize_t H = labels.shape(0), W = labels.shape(1);
  U8Array edges({H, W});
  coersu::U8Map edges_m(edges.mutable_data(), H, W);
  coersu::label_edges(coersu::ConstI32Map(labels.data(), H, W), edges_m);
  return edges;
}

long long edge_mismatch(const py::object& edges_o, const py::object& truth_o, int tol_px) {
  auto edges = require<std::uint8_t>(edges_o, "edges", {-1, -1});
  const py::ssize_t H = edges.shape(0), W = edges.shape(1);
  auto truth = require<std::uint8_t>(truth_o, "truth", {H, W});
  if (tol_px < 0) throw py::value_error("tol_px: must be >= 0, got " + std::to_string(tol_px));
  const coersu::ConstU8Map e(edges.data(), H, W), t(truth.data(), H, W);
  py::gil_scoped_release release;
  return coersu::edge_mismatch(e, t, tol_px);
}

DArray region_moments(const py::object& labels_o, int n, const py::object& rgb_o) {
  auto labels = require<std::int32_t>(labels_o, "labels", {-1, -1});
  const py::ssize_t H = labels.shape(0), W = labels.shape(1);
  auto rgb = require<std::uint8_t>(rgb_o, "rgb", {H, W, 3});
  // before the (n, 17) allocation: labels lie in [0, n], more labels than pixels is absurd
  if (n < 0 || n > H * W) {
    throw py::value_error("n: must be in [0, H * W] = [0, " + std::to_string(H * W) + "], got " +
                          std::to_string(n));
  }
  DArray out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(coersu::kMomentColumns)});
  coersu::DMap out_m(out.mutable_data(), n, coersu::kMomentColumns);
  const coersu::ConstI32Map l(labels.data(), H, W);
  const coersu::ConstU8Map c(rgb.data(), H, 3 * W);
  value_errors([&] {
    py::gil_scoped_release release;
    coersu::region_moments(l, n, c, out_m);
    return 0;
  });
  return out;
}

}  // namespace

void expose_coersu(py::module_& m) {
  const coersu::SegmentParams d;
  m.def("coersu_segment", &segment, py::arg("rgb"), py::kw_only(), py::arg("zoom") = d.zoom,
        py::arg("sigma_px") = d.sigma_px, py::arg("edge_low") = d.edge_low,
        py::arg("edge_high") = d.edge_high, py::arg("color_tol") = d.color_tol,
        py::arg("min_area_px") = d.min_area_px, py::arg("bg_tol") = d.bg_tol,
        py::arg("sat_gate") = d.sat_gate, py::arg("grow_px") = d.grow_px,
        R"doc(COERSU's region-edge segmentation of an (H, W, 3) uint8 colour image with its
nine tuned parameters (seed 002 §3.1): zoom-out, Gaussian smoothing, Sobel colour
gradient with hysteresis edges, colour region growing between the edges, background
regions by colour (and saturation gate), edge absorption, objects of at least
min_area_px. Returns (labels (H, W) int32, n, edges (H, W) uint8). See camproj/coersu.hpp.)doc");
  m.def("coersu_label_edges", &label_edges, py::arg("labels"),
        "Edge image (H, W) uint8 of a label image: 1 where a 4-neighbour has another label.");
  m.def("coersu_edge_mismatch", &edge_mismatch, py::arg("edges"), py::arg("truth"), py::kw_only(),
        py::arg("tol_px") = 1,
        R"doc(Eq. 1's error_i: edge pixels farther than tol_px (Chebyshev) from any edge of
the other image, counted both ways (tol_px = 0: the mismatching pixels).)doc");
  m.def("coersu_region_moments", &region_moments, py::arg("labels"), py::arg("n"), py::arg("rgb"),
        R"doc((n, 17) float64 per label 1..n: m00 m10 m01 mu20 mu11 mu02 nu20 nu11 nu02 A B
theta_rad perimeter_px area_px mean_r mean_g mean_b (seed 002 Eqs. 2-5, 7).)doc");
}

}  // namespace camproj::bindings
