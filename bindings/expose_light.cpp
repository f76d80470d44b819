// Binding of camproj/light.hpp: camproj._core.composite_projector.
// Seed §2.1 (projector as the dual of a pinhole camera), §3.4 (bitmap displayed by the
// projector).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "camproj/light.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using light::ConstFMap;
using light::ConstU8Map;
using light::FMap;
using light::U8Map;

Eigen::Matrix3d to_matrix3(const py::array_t<double, py::array::c_style>& a) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(a.data());
}

Eigen::Matrix4d to_matrix4(const py::array_t<double, py::array::c_style>& a) {
  return Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data());
}

py::tuple composite_projector(const py::object& room_o, const py::object& albedo_o,
                              const py::object& depth_o, const py::object& K_cam_o,
                              const py::object& T_p_c_o, const py::object& shadow_o,
                              const py::object& K_shadow_o, const py::object& bitmap_o,
                              const py::object& K_proj_o, double room_gain,
                              double projector_irradiance, double black_level, double shadow_bias_m,
                              double shadow_bias_rel, const py::object& out_o,
                              const py::object& irr_o) {
  auto room = require<std::uint8_t>(room_o, "room", {-1, -1, 3});
  auto albedo = require<std::uint8_t>(albedo_o, "albedo", {-1, -1, 3});
  auto depth = require<float>(depth_o, "depth_m", {-1, -1});
  auto K_cam = require<double>(K_cam_o, "K_cam", {3, 3});
  auto T_p_c = require<double>(T_p_c_o, "T_p_c", {4, 4});
  auto shadow = require<float>(shadow_o, "shadow_depth_m", {-1, -1});
  auto K_shadow = require<double>(K_shadow_o, "K_shadow", {3, 3});
  const bool bitmap_rgb = py::isinstance<py::array>(bitmap_o) &&
                          py::reinterpret_borrow<py::array>(bitmap_o).ndim() == 3;
  auto bitmap = bitmap_rgb ? require<std::uint8_t>(bitmap_o, "bitmap", {-1, -1, 3})
                           : require<std::uint8_t>(bitmap_o, "bitmap", {-1, -1});
  auto K_proj = require<double>(K_proj_o, "K_proj", {3, 3});

  const py::ssize_t H = room.shape(0), W = room.shape(1);
  if (albedo.shape(0) != H || albedo.shape(1) != W) {
    throw py::value_error("albedo: shape " + shape_string(albedo) + " must equal room's shape " +
                          shape_string(room));
  }
  if (depth.shape(0) != H || depth.shape(1) != W) {
    throw py::value_error("depth_m: shape " + shape_string(depth) + " must be (H, W) of room's " +
                          shape_string(room));
  }
  if (bitmap.shape(0) < 1 || bitmap.shape(1) < 1) {
    throw py::value_error("bitmap: must not be empty, got shape " + shape_string(bitmap));
  }
  if (shadow.shape(0) < 1 || shadow.shape(1) < 1) {
    throw py::value_error("shadow_depth_m: must not be empty, got shape " + shape_string(shadow));
  }

  py::array_t<std::uint8_t, py::array::c_style> out;
  if (out_o.is_none()) {
    out = py::array_t<std::uint8_t, py::array::c_style>({H, W, py::ssize_t{3}});
  } else {
    out = require<std::uint8_t>(out_o, "out", {H, W, 3}, /*writable=*/true);
  }
  py::array_t<float, py::array::c_style> irr;
  if (irr_o.is_none()) {
    irr = py::array_t<float, py::array::c_style>({H, W, py::ssize_t{3}});
  } else {
    irr = require<float>(irr_o, "irradiance_out", {H, W, 3}, /*writable=*/true);
  }

  const Eigen::Matrix3d Kc = to_matrix3(K_cam), Ks = to_matrix3(K_shadow), Kp = to_matrix3(K_proj);
  const Eigen::Matrix4d T = to_matrix4(T_p_c);
  light::CompositeParams params;
  params.room_gain = room_gain;
  params.projector_irradiance = projector_irradiance;
  params.black_level = black_level;
  params.shadow_bias_m = shadow_bias_m;
  params.shadow_bias_rel = shadow_bias_rel;
  const int channels = bitmap_rgb ? 3 : 1;

  const ConstU8Map room_m(room.data(), H, 3 * W);
  const ConstU8Map albedo_m(albedo.data(), H, 3 * W);
  const ConstFMap depth_m(depth.data(), H, W);
  const ConstFMap shadow_m(shadow.data(), shadow.shape(0), shadow.shape(1));
  const ConstU8Map bitmap_m(bitmap.data(), bitmap.shape(0), channels * bitmap.shape(1));
  U8Map out_m(out.mutable_data(), H, 3 * W);
  FMap irr_m(irr.mutable_data(), H, 3 * W);
  {
    // Validation errors (std::invalid_argument -> ValueError) may be thrown in here; the
    // GIL is taken back while the exception unwinds.
    py::gil_scoped_release release;
    light::composite_projector(room_m, albedo_m, depth_m, Kc, T, shadow_m, Ks, bitmap_m, channels,
                               Kp, params, out_m, irr_m);
  }
  return py::make_tuple(out, irr);
}

}  // namespace

void expose_light(py::module_& m) {
  using namespace pybind11::literals;
  m.def("composite_projector", &composite_projector,
        R"doc(Composite the light of a projector onto a camera image rendered under room light.

The projector is the dual of a pinhole camera (seed section 2.1, "projecting out"); it shows
``bitmap`` (seed section 3.4). Each camera pixel is back-projected with ``depth_m`` and
``K_cam``, moved to the projector frame with ``T_p_c``, projected with ``K_proj`` to sample the
bitmap (bilinear, gamma 2.2 per texel, ``black_level`` floor), shadow-tested against
``shadow_depth_m`` (rendered with ``K_shadow``, 3x3 percentage-closer filtering), and lit with
irradiance ``projector_irradiance * e * cos / r**2``. The camera sees
``room_gain * lin(room) + lin(albedo) * E`` encoded back to 8 bits (saturating at 255).
The full math is in cpp/include/camproj/light.hpp and camproj.reference.light.

Arguments: room, albedo (H,W,3) uint8; depth_m (H,W) float32 metres (0 = no surface);
K_cam, K_shadow, K_proj (3,3) float64; T_p_c (4,4) float64 (p_p = T_p_c @ p_c);
shadow_depth_m (Hs,Ws) float32; bitmap (Hp,Wp) or (Hp,Wp,3) uint8; out (H,W,3) uint8 and
irradiance_out (H,W,3) float32, writable, allocated when None (out may be room itself).

Returns (out, irradiance). Raises TypeError for a wrong dtype, ValueError for a wrong
shape, layout, read-only output, inconsistent shapes or out-of-range parameters.)doc",
        "room"_a, "albedo"_a, "depth_m"_a, "K_cam"_a, "T_p_c"_a, "shadow_depth_m"_a, "K_shadow"_a,
        "bitmap"_a, "K_proj"_a, py::kw_only(), "room_gain"_a = 1.0, "projector_irradiance"_a = 1.6,
        "black_level"_a = 0.002, "shadow_bias_m"_a = 0.004, "shadow_bias_rel"_a = 0.005,
        "out"_a = py::none(), "irradiance_out"_a = py::none());
}

}  // namespace camproj::bindings
