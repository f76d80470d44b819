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
using Array = py::array_t<double, py::array::c_style>;

/// The arguments both bindings share, validated: points (n x 3), px (n x 2), K, the five
/// distortion coefficients and the guess (R0, t0).
struct PnpArgs {
  Array X, px, K, dist, R0, t0;
};

PnpArgs require_pnp_args(const py::object& X_o, const py::object& px_o, const py::object& K_o,
                         const py::object& dist_o, const py::object& R_o, const py::object& t_o) {
  PnpArgs a;
  a.X = require<double>(X_o, "points", {-1, 3});
  a.px = require<double>(px_o, "px", {a.X.shape(0), 2});
  a.K = require<double>(K_o, "K", {3, 3});
  a.dist = require<double>(dist_o, "dist", {5});
  a.R0 = require<double>(R_o, "R0", {3, 3});
  a.t0 = require<double>(t_o, "t0", {3});
  return a;
}

py::tuple refine_pose(const py::object& X_o, const py::object& px_o, const py::object& K_o,
                      const py::object& dist_o, const py::object& R_o, const py::object& t_o,
                      int max_iterations, double step_tol) {
  const PnpArgs a = require_pnp_args(X_o, px_o, K_o, dist_o, R_o, t_o);
  const auto &X = a.X, &px = a.px, &K = a.K, &dist = a.dist, &R0 = a.R0, &t0 = a.t0;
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

using RowMat4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

py::array_t<double> mat(const Eigen::Matrix4d& T) {
  py::array_t<double> out({4, 4});
  Eigen::Map<RowMat4>(out.mutable_data()) = T;
  return out;
}

py::tuple pose_step(const py::object& X_o, const py::object& px_o, const py::object& K_o,
                    const py::object& dist_o, const py::object& R_o, const py::object& t_o,
                    bool refine, const py::object& T_o, double W, const py::object& Rs_o,
                    const py::object& ts_o, double forget) {
  const PnpArgs a = require_pnp_args(X_o, px_o, K_o, dist_o, R_o, t_o);
  const auto &X = a.X, &px = a.px, &K = a.K, &dist = a.dist, &R0 = a.R0, &t0 = a.t0;
  auto T = require<double>(T_o, "T_a_c", {4, 4});
  auto Rs = require<double>(Rs_o, "R_sum", {3, 3});
  auto ts = require<double>(ts_o, "t_sum", {3});
  pnp::ArmMean mean;
  mean.W = W;
  mean.R = Eigen::Map<const RowMat3>(Rs.data());
  mean.t = Eigen::Map<const Eigen::Vector3d>(ts.data());
  const pnp::PoseStep step = pnp::pose_step(Eigen::Map<const Rows3>(X.data(), X.shape(0), 3),
                                            Eigen::Map<const Rows2>(px.data(), px.shape(0), 2),
                                            Eigen::Map<const RowMat3>(K.data()), dist.data(),
                                            Eigen::Map<const RowMat3>(R0.data()),
                                            Eigen::Map<const Eigen::Vector3d>(t0.data()), refine,
                                            Eigen::Map<const RowMat4>(T.data()), mean, forget);
  py::array_t<double> R_sum({3, 3}), t_sum(3);
  Eigen::Map<RowMat3>(R_sum.mutable_data()) = step.mean.R;
  Eigen::Map<Eigen::Vector3d>(t_sum.mutable_data()) = step.mean.t;
  return py::make_tuple(step.ok, mat(step.T_w_c_pnp), mat(step.T_w_a), step.mean.W, R_sum, t_sum,
                        mat(step.T_w_c));
}

}  // namespace

void expose_pnp(py::module_& m) {
  m.def("pose_step", &pose_step, py::arg("points"), py::arg("px"), py::arg("K"), py::arg("dist"),
        py::arg("R0"), py::arg("t0"), py::arg("refine"), py::arg("T_a_c"), py::arg("W"),
        py::arg("R_sum"), py::arg("t_sum"), py::arg("forget"),
        "(ok, T_w_c_pnp, T_w_a, W, R_sum, t_sum, T_w_c): one update of the servo's pose "
        "estimator (camproj.servo.pose.PoseEstimator, camproj/pnp.hpp): this frame's PnP pose "
        "(refine_pose from the guess (R0, t0) = T_c_w when refine, else (R0, t0) itself), "
        "the reading of the arm's frame it gives, weighted by the points' spread to the "
        "fourth power, the forgetting sums (W, R_sum, t_sum) after it, the estimate T_w_a "
        "and T_w_a T_a_c. Where ok is False the sums come back unchanged. Bad input raises "
        "ValueError or TypeError.");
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
