// Bindings of camproj/dots.hpp: camproj._core.recentre_on_dots.
// The servo's tracked points moved to the intensity centroids of their dots.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "camproj/dots.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

py::array_t<double> recentre_on_dots(const py::object& img_o, const py::object& px_o,
                                     const py::object& r_o, double min_peak) {
  auto img = require<std::uint8_t>(img_o, "img", {-1, -1});
  auto px = require<double>(px_o, "px", {-1, 2});
  const auto n = px.shape(0);
  auto r = require<std::int32_t>(r_o, "radius_px", {n});
  py::array_t<double> out({n, py::ssize_t{2}});
  const ConstU8Map map(img.data(), img.shape(0), img.shape(1));
  dots::recentre_on_dots(map, px.data(), r.data(), static_cast<int>(n), min_peak,
                         out.mutable_data());
  return out;
}

}  // namespace

void expose_dots(py::module_& m) {
  m.def("recentre_on_dots", &recentre_on_dots, py::arg("img"), py::arg("px"), py::arg("radius_px"),
        py::kw_only(), py::arg("min_peak") = 0.0,
        "px (N, 2 float64, x y) with each point moved to the intensity centroid of the dot in "
        "the (2r+1)^2 window of img (uint8 grey) about it, r = radius_px[i] (int32, >= 0): the "
        "pixels above half way from the border's median to the window's peak, weighted by "
        "how far. A point whose window leaves the image, whose peak is less than min_peak "
        "above the median, or that is not finite is kept. A new array; a negative radius or "
        "a non-finite min_peak raises ValueError.");
}

}  // namespace camproj::bindings
