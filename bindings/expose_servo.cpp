// Bindings of camproj/servo.hpp: camproj._core.SipvsGains, sipvs_step, IbvsVisp, PbvsVisp.
// Seed §2.3 and §4 (SIPVS, the seed's ref. 26; PBVS / IBVS baselines through ViSP).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "camproj/servo.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using servo::check_gains;
using servo::IbvsVisp;
using servo::PbvsVisp;
using servo::Points4;
using servo::sipvs_step;
using servo::SipvsGains;
using servo::SipvsStep;
using servo::Vector6d;

using DArray = py::array_t<double, py::array::c_style>;

Points4 points_arg(const py::object& o, const char* name) {
  auto a = require<double>(o, name, {4, 2});
  return Eigen::Map<const Points4>(a.data());
}

Eigen::Vector4d vector4_arg(const py::object& o, const char* name) {
  auto a = require<double>(o, name, {4});
  return Eigen::Map<const Eigen::Vector4d>(a.data());
}

Vector6d vector6_arg(const py::object& o, const char* name) {
  auto a = require<double>(o, name, {6});
  return Eigen::Map<const Vector6d>(a.data());
}

DArray to_array(const Vector6d& v) {
  DArray out(6);
  std::copy(v.data(), v.data() + 6, out.mutable_data());
  return out;
}

DArray to_array(const Eigen::Vector4d& v) {
  DArray out(4);
  std::copy(v.data(), v.data() + 4, out.mutable_data());
  return out;
}

}  // namespace

void expose_servo(py::module_& m) {
  py::class_<SipvsGains>(m, "SipvsGains",
                         "Gains of sipvs_step: gain (λ, 1/s), alpha_image, alpha_pose (block "
                         "weights), depth_gain (γ in [0, 2)), depth_reg (ε₀, (m/s)²), z_min, "
                         "z_max (m).")
      .def(py::init([](double gain, double alpha_image, double alpha_pose, double depth_gain,
                       double depth_reg, double z_min, double z_max) {
             SipvsGains g{gain, alpha_image, alpha_pose, depth_gain, depth_reg, z_min, z_max};
             check_gains(g);
             return g;
           }),
           py::kw_only(), py::arg("gain") = SipvsGains{}.gain,
           py::arg("alpha_image") = SipvsGains{}.alpha_image,
           py::arg("alpha_pose") = SipvsGains{}.alpha_pose,
           py::arg("depth_gain") = SipvsGains{}.depth_gain,
           py::arg("depth_reg") = SipvsGains{}.depth_reg, py::arg("z_min") = SipvsGains{}.z_min,
           py::arg("z_max") = SipvsGains{}.z_max)
      .def_readwrite("gain", &SipvsGains::gain)
      .def_readwrite("alpha_image", &SipvsGains::alpha_image)
      .def_readwrite("alpha_pose", &SipvsGains::alpha_pose)
      .def_readwrite("depth_gain", &SipvsGains::depth_gain)
      .def_readwrite("depth_reg", &SipvsGains::depth_reg)
      .def_readwrite("z_min", &SipvsGains::z_min)
      .def_readwrite("z_max", &SipvsGains::z_max)
      .def("__repr__", [](const SipvsGains& g) {
        return "SipvsGains(gain=" + std::to_string(g.gain) +
               ", alpha_image=" + std::to_string(g.alpha_image) +
               ", alpha_pose=" + std::to_string(g.alpha_pose) +
               ", depth_gain=" + std::to_string(g.depth_gain) +
               ", depth_reg=" + std::to_string(g.depth_reg) + ", z_min=" + std::to_string(g.z_min) +
               ", z_max=" + std::to_string(g.z_max) + ")";
      });

  m.def(
      "sipvs_step",
      [](const py::object& points, const py::object& goal_points, const py::object& pose_error,
         const py::object& depths, const py::object& v_prev, const py::object& points_velocity,
         const py::object& gains_o) {
        const Points4 s = points_arg(points, "points");
        const Points4 sd = points_arg(goal_points, "goal_points");
        const Vector6d p = vector6_arg(pose_error, "pose_error");
        const Eigen::Vector4d z = vector4_arg(depths, "depths");
        const Vector6d vp = vector6_arg(v_prev, "v_prev");
        const Points4 ds = points_arg(points_velocity, "points_velocity");
        SipvsGains g;
        if (!gains_o.is_none()) {
          if (!py::isinstance<SipvsGains>(gains_o)) {
            throw py::type_error("gains: expected a camproj._core.SipvsGains");
          }
          g = gains_o.cast<SipvsGains>();
        }
        const SipvsStep r = sipvs_step(s, sd, p, z, vp, ds, g);
        return py::make_tuple(to_array(r.twist), to_array(r.depths));
      },
      py::arg("points"), py::arg("goal_points"), py::arg("pose_error"), py::arg("depths"),
      py::arg("v_prev"), py::arg("points_velocity"), py::arg("gains") = py::none(),
      "One SIPVS step. points, goal_points, points_velocity: (4, 2) float64 normalised image "
      "coordinates (and their measured rate, 1/s); pose_error: (6,) [c*t_c, θu] of the current "
      "camera in the goal camera; depths: (4,) the depth estimates (m); v_prev: (6,) the twist "
      "applied over the last step. Returns (twist (6,), depths (4,) updated).");

  py::class_<IbvsVisp>(m, "IbvsVisp",
                       "IBVS on 4 points through ViSP vpServo (EYEINHAND_CAMERA, interaction "
                       "CURRENT, pseudo-inverse, constant gain).")
      .def(py::init<double>(), py::arg("gain"))
      .def_property_readonly("gain", &IbvsVisp::gain)
      .def(
          "step",
          [](IbvsVisp& self, const py::object& points, const py::object& goal_points,
             const py::object& depths) {
            const Points4 s = points_arg(points, "points");
            const Points4 sd = points_arg(goal_points, "goal_points");
            const Eigen::Vector4d z = vector4_arg(depths, "depths");
            return to_array(self.step(s, sd, z));
          },
          py::arg("points"), py::arg("goal_points"), py::arg("depths"),
          "twist (6,) = -λ L_s(s, Z)⁺ (s - s*)");

  py::class_<PbvsVisp>(m, "PbvsVisp",
                       "PBVS on (c*t_c, θu) through ViSP vpServo (vpFeatureTranslation cdMc, "
                       "vpFeatureThetaU cdRc, EYEINHAND_CAMERA, CURRENT, constant gain).")
      .def(py::init<double>(), py::arg("gain"))
      .def_property_readonly("gain", &PbvsVisp::gain)
      .def(
          "step",
          [](PbvsVisp& self, const py::object& pose_error) {
            return to_array(self.step(vector6_arg(pose_error, "pose_error")));
          },
          py::arg("pose_error"), "twist (6,) = -λ L_p⁺ p");
}

}  // namespace camproj::bindings
