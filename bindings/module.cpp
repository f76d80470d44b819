// camproj._core: the pybind11 module. Each kernel family of cpp/include/camproj/ has
// one expose_<family>.cpp here that mirrors its header.
#include <pybind11/pybind11.h>

#include <Eigen/Core>

namespace py = pybind11;

namespace camproj::bindings {
void expose_light(py::module_& m);
void expose_saliency(py::module_& m);
void expose_cloud(py::module_& m);
void expose_raster(py::module_& m);
void expose_track(py::module_& m);
void expose_servo(py::module_& m);
void expose_plane(py::module_& m);
void expose_separate(py::module_& m);
void expose_vocab(py::module_& m);
void expose_ferns(py::module_& m);
void expose_coersu(py::module_& m);
void expose_holes(py::module_& m);
void expose_dots(py::module_& m);
void expose_pnp(py::module_& m);
}  // namespace camproj::bindings

PYBIND11_MODULE(_core, m) {
  m.doc() = "camproj C++ core: per-frame kernels on Eigen, OpenCV and ViSP";
  py::dict info;
  info["eigen"] = std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                  "." + std::to_string(EIGEN_MINOR_VERSION);
  info["opencv"] = CAMPROJ_OPENCV_VERSION;
  info["visp"] = CAMPROJ_VISP_VERSION;
#ifdef NDEBUG
  info["build_type"] = "Release";
#else
  info["build_type"] = "Debug";
#endif
  m.attr("build_info") = info;
  camproj::bindings::expose_light(m);
  camproj::bindings::expose_saliency(m);
  camproj::bindings::expose_cloud(m);
  camproj::bindings::expose_raster(m);
  camproj::bindings::expose_track(m);
  camproj::bindings::expose_servo(m);
  camproj::bindings::expose_plane(m);
  camproj::bindings::expose_separate(m);
  camproj::bindings::expose_vocab(m);
  camproj::bindings::expose_ferns(m);
  camproj::bindings::expose_coersu(m);
  camproj::bindings::expose_holes(m);
  camproj::bindings::expose_dots(m);
  camproj::bindings::expose_pnp(m);
}
