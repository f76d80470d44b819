// Bindings of camproj/holes.hpp: camproj._core.fill_surface_holes.
// Hole filling of recorded depth: each hole whose rim fits one plane filled from it.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "camproj/holes.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

py::array_t<float> fill_surface_holes(const py::object& depth_o, int max_hole_px,
                                      double hole_fit_rms_m) {
  return depth_to_depth(depth_o, [&](const ConstFMap& in, FMap& out) {
    holes::fill_surface_holes(in, max_hole_px, hole_fit_rms_m, out);
  });
}

}  // namespace

void expose_holes(py::module_& m) {
  m.def("fill_surface_holes", &fill_surface_holes, py::arg("depth_m"), py::kw_only(),
        py::arg("max_hole_px") = 2500, py::arg("hole_fit_rms_m") = 0.006,
        "depth_m (float32 metres, z <= 0: a hole) with each hole inside one surface filled: "
        "an 8-connected hole of at most max_hole_px pixels, off the image border, whose rim "
        "(the readings within 2 px) fits a plane z = a u + b v + c to hole_fit_rms_m RMS "
        "(after dropping rim readings 5 hole_fit_rms_m off a first fit; >= 90 % kept) "
        "takes that plane's depth. A copy; +inf depth raises ValueError.");
}

}  // namespace camproj::bindings
