// Bindings of camproj/pnp.hpp: camproj._core.refine_pose.
// The wrist camera's pose from the servo's tracked points, refined from a guess.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "camproj/pnp.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using Rows3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Rows2 = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

py::tuple refine_pose(const py::object& X_o, const py::object& px_o, const py::object& K_o,
                      const py::object& dist_o, const py::object& R_o, const py::object& t_o,
                      int max_iterations, double step_tol) {
  auto X = require<double>(X_o, "points", {-1, 3});
  auto px = require<double>(px_o, "px", {X.shape(0), 2});
  auto K = require<double>(K_o, "K", {3, 3});
  auto dist = require<double>(dist_o, "dist", {5});
  auto R0 = require<double>(R_o, "R0", {3, 3});
  auto t0 = require<double>(t_o, "t0", {3});
  const Eigen::Map<const Rows3> Xm(X.data(), X.shape(0), 3);
  const Eigen::Map<const Rows2> pm(px.data(), px.shape(0), 2);
  const Eigen::Matrix3d Km =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K.data());
  const Eigen::Matrix3d Rm =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R0.data());
  const Eigen::Vector3d tm(t0.data()[0], t0.data()[1], t0.data()[2]);
  const pnp::PoseFit fit =
      pnp::refine_pose(Xm, pm, Km, dist.data(), Rm, tm, max_iterations, step_tol);
  py::array_t<double> R({3, 3}), t(3);
  Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R.mutable_data()) = fit.R;
  Eigen::Map<Eigen::Vector3d>(t.mutable_data()) = fit.t;
  return py::make_tuple(fit.ok, R, t, fit.iterations, fit.rms_px);
}

}  // namespace

void expose_pnp(py::module_& m) {
  m.def("refine_pose", &refine_pose, py::arg("points"), py::arg("px"), py::arg("K"),
        py::arg("dist"), py::arg("R0"), py::arg("t0"), py::kw_only(),
        py::arg("max_iterations") = 50, py::arg("step_tol") = 1e-12,
        "(ok, R, t, iterations, rms_px): the pose Y = R X + t of the camera minimising the "
        "squared reprojection errors of points (n x 3 float64, n >= 3) at px (n x 2 float64, "
        "distorted pixels) through K (3 x 3 pinhole) and dist (k1, k2, p1, p2, k3), by "
        "Levenberg-Marquardt from the guess (R0, t0): OpenCV's solvePnP objective "
        "(SOLVEPNP_ITERATIVE with an extrinsic guess). ok: finite, every point in front. "
        "Non-finite input, n < 3 or a bad K raise ValueError.");
}

}  // namespace camproj::bindings
