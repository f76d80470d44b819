// Binding of camproj/saliency.hpp: camproj._core.saliency (and its two building blocks,
// saliency_normalize and saliency_feature_weight).
// Itti et al. 1998 saliency with seed §3.3 (disparity as a saliency feature) and seed §2.2
// (information-theoretic feature map weighting).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <array>
#include <string>

#include "camproj/saliency.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using saliency::ConstFMap;
using saliency::ConstU8Map;
using saliency::FMap;

using FArray = py::array_t<float, py::array::c_style>;

py::tuple saliency_map(const py::object& rgb_o, const py::object& disparity_o, double weight_tau) {
  auto rgb = require<std::uint8_t>(rgb_o, "rgb", {-1, -1, 3});
  auto disparity = require<float>(disparity_o, "disparity", {-1, -1});
  const py::ssize_t H = rgb.shape(0), W = rgb.shape(1);
  if (disparity.shape(0) != H || disparity.shape(1) != W) {
    throw py::value_error("disparity: shape " + shape_string(disparity) +
                          " must be (H, W) of rgb's " + shape_string(rgb));
  }
  if (H % 4 != 0 || W % 4 != 0 || H < saliency::kMinSize || W < saliency::kMinSize) {
    throw py::value_error("rgb: height and width must be multiples of 4 and >= " +
                          std::to_string(saliency::kMinSize) + ", got shape " + shape_string(rgb));
  }
  const py::ssize_t h = H / 4, w = W / 4;
  FArray sal({h, w});
  FArray cons({py::ssize_t{saliency::kFeatures}, h, w});
  FArray weights(py::ssize_t{saliency::kFeatures});
  std::array<float, saliency::kFeatures> wts{};
  const ConstU8Map rgb_m(rgb.data(), H, 3 * W);
  const ConstFMap disp_m(disparity.data(), H, W);
  FMap sal_m(sal.mutable_data(), h, w);
  FMap cons_m(cons.mutable_data(), saliency::kFeatures * h, w);
  {
    // std::invalid_argument (-> ValueError) may be thrown in here; the GIL is taken back
    // while the exception unwinds.
    py::gil_scoped_release release;
    saliency::saliency(rgb_m, disp_m, weight_tau, sal_m, cons_m, wts);
  }
  for (int i = 0; i < saliency::kFeatures; ++i) weights.mutable_data()[i] = wts[i];
  return py::make_tuple(sal, cons, weights);
}

FArray normalize(const py::object& map_o, double floor) {
  auto m = require<float>(map_o, "map", {-1, -1});
  const py::ssize_t h = m.shape(0), w = m.shape(1);
  FArray out({h, w});
  const ConstFMap m_m(m.data(), h, w);
  FMap out_m(out.mutable_data(), h, w);
  saliency::normalize_map(m_m, static_cast<float>(floor), out_m);
  return out;
}

float feature_weight(const py::object& map_o, double weight_tau) {
  auto m = require<float>(map_o, "map", {-1, -1});
  const ConstFMap m_m(m.data(), m.shape(0), m.shape(1));
  return saliency::feature_weight(m_m, weight_tau);
}

}  // namespace

void expose_saliency(py::module_& m) {
  using namespace pybind11::literals;
  m.def("saliency", &saliency_map,
        R"doc(Saliency map of an RGB image and its pre-processed disparity.

The Itti-Koch-Niebur model (Itti et al. 1998, IEEE PAMI) on a 9-level Gaussian pyramid:
intensity, colour (RG / BY opponency) and orientation (4 Gabor filters) centre-surround
feature maps, each normalised by Itti's N(.) at level 2 and summed into conspicuity maps,
plus the disparity as a fourth feature (seed section 3.3: after table / background removal
it is object-only, so it is used directly, normalised by N(.)). The four conspicuity maps
M_i are weighted as in seed section 2.2: p(M) = sum M_tau / sum M with M_tau = M where
M > tau max M, W(M) = -ln p(M), S = sum W_i M_i scaled to [0, 1]. The full math is in
cpp/include/camproj/saliency.hpp and camproj.reference.saliency (its numpy twin).

Arguments: rgb (H, W, 3) uint8, RGB order; disparity (H, W) float32, nonzero on the objects
only, any positive scale (NaN, inf, negatives count as 0); H and W multiples of 4 and
>= 64; weight_tau in [0, 1).

Returns (saliency (H/4, W/4) float32 in [0, 1] (all zeros when nothing is salient),
conspicuity (4, H/4, W/4) float32 [intensity, colour, orientation, disparity],
weights (4,) float32). Raises TypeError for a wrong dtype, ValueError for a wrong shape,
size, layout or weight_tau.)doc",
        "rgb"_a, "disparity"_a, py::kw_only(), "weight_tau"_a = 0.5);
  m.def("saliency_normalize", &normalize,
        R"doc(Itti's map normalisation N(map, floor), as used inside saliency().

map (h, w) float32, finite and >= 0. With m = max(map): zeros when m <= floor; else the map
scaled to [0, 1] times (1 - mbar)^2, mbar the mean of the local maxima (> 0.05 m, > the
8-neighbours before them in raster order, >= those after) other than the first global
maximum (0 without any). Returns a new (h, w) float32 array.)doc",
        "map"_a, py::kw_only(), "floor"_a = 0.0);
  m.def("saliency_feature_weight", &feature_weight,
        R"doc(The weight W(M) = -ln p(M) of one map (seed section 2.2), as used inside saliency().

p(M) = sum M_tau / sum M, M_tau = M where M > float32(weight_tau) * max M (else 0); 0 for a
map with sum M = 0. map (h, w) float32, >= 0; weight_tau in [0, 1).)doc",
        "map"_a, py::kw_only(), "weight_tau"_a = 0.5);
}

}  // namespace camproj::bindings
