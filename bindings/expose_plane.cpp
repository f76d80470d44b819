// Bindings of camproj/plane.hpp: camproj._core.fit_support_plane.
// Support plane from depth alone: RANSAC over the cloud, then the SVD refinement of the
// seed's §3.2 on its inliers.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>

#include "camproj/plane.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using plane::PlaneFit;
using plane::PlaneFitParams;

py::dict fit_support_plane(const py::object& depth_o, const py::object& K_o, int stride_px,
                           int iterations, double inlier_m, double max_normal_y,
                           int refine_iterations, std::uint64_t seed, double confidence) {
  auto depth = require<float>(depth_o, "depth_m", {-1, -1});
  auto K = require<double>(K_o, "K", {3, 3});
  const ConstFMap dmap(depth.data(), depth.shape(0), depth.shape(1));
  const Eigen::Matrix3d Km =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K.data());
  PlaneFitParams p;
  p.stride_px = stride_px;
  p.iterations = iterations;
  p.inlier_m = inlier_m;
  p.max_normal_y = max_normal_y;
  p.refine_iterations = refine_iterations;
  p.seed = seed;
  p.confidence = confidence;
  PlaneFit fit;
  {
    py::gil_scoped_release release;
    fit = plane::fit_support_plane(dmap, Km, p);
  }
  py::array_t<double> plane(4);
  for (int i = 0; i < 4; ++i) plane.mutable_at(i) = fit.plane[i];
  py::dict out;
  out["found"] = fit.found;
  out["plane"] = plane;
  out["hypothesis_inliers"] = fit.hypothesis_inliers;
  out["inliers"] = fit.inliers;
  out["rms_m"] = fit.rms_m;
  return out;
}

py::array_t<float> remove_flying_pixels(const py::object& depth_o, float support_abs_m,
                                        float support_rel, int min_support) {
  return depth_to_depth(depth_o, [&](const ConstFMap& in, FMap& out) {
    plane::remove_flying_pixels(in, support_abs_m, support_rel, min_support, out);
  });
}

}  // namespace

void expose_plane(py::module_& m) {
  m.def("remove_flying_pixels", &remove_flying_pixels, py::arg("depth_m"), py::kw_only(),
        py::arg("support_abs_m") = 0.006f, py::arg("support_rel") = 0.01f,
        py::arg("min_support") = 2,
        "depth_m (float32 metres, 0 = hole) with its flying and speckle pixels set to 0: a "
        "reading with a neighbour that disagrees with it (by more than max(support_abs_m, "
        "support_rel z)) and fewer than min_support agreeing neighbours. Non-finite or "
        "non-positive readings come out 0.");
  m.def("fit_support_plane", &fit_support_plane, py::arg("depth_m"), py::arg("K"), py::kw_only(),
        py::arg("stride_px") = 8, py::arg("iterations") = 100, py::arg("inlier_m") = 0.01,
        py::arg("max_normal_y") = -0.5, py::arg("refine_iterations") = 2, py::arg("seed") = 0,
        py::arg("confidence") = 0.999,
        "Support plane [nx, ny, nz, d] (d > 0) of a depth map (float32 metres, 0 = hole) by "
        "RANSAC over a strided sample, then the SVD refinement of seed Sec. 3.2 on the "
        "full-image inliers. Returns a dict: found, plane, hypothesis_inliers, inliers, rms_m.");
}

}  // namespace camproj::bindings
