// Bindings of camproj/ferns.hpp: camproj._core.FernsModel, ferns_train, ferns_classify,
// ferns_warp, ferns_box_sums. Random ferns (Ozuysal et al., TPAMI 2010) for the fine
// motion of seed 003 §III-B.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <cstdint>
#include <string>

#include "camproj/ferns.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

ConstU8Map u8_map(const py::array_t<std::uint8_t, py::array::c_style>& a) {
  return ConstU8Map(a.data(), a.shape(0), a.shape(1));
}
ConstI32Map i32_map(const py::array_t<std::int32_t, py::array::c_style>& a, py::ssize_t cols) {
  return ConstI32Map(a.data(), a.shape(0), cols);
}

ferns::Model train(const py::object& tmpl_o, const py::object& kp_o, const py::object& pairs_o,
                   const py::object& warps_o, int patch_radius, int box_radius, double prior,
                   int background) {
  auto tmpl = require<std::uint8_t>(tmpl_o, "template", {-1, -1});
  auto kp = require<std::int32_t>(kp_o, "keypoints", {-1, 2});
  auto pairs = require<std::int32_t>(pairs_o, "pairs", {-1, -1, 4});
  auto warps = require<double>(warps_o, "warps", {-1, 2, 3});
  if (background < 0 || background > 255) throw py::value_error("background: must be in [0, 255]");
  // a double here, checked before the narrowing to the kernel's float
  if (!(prior > 0.0) || !(prior <= 1e30)) {
    throw py::value_error("prior: must be in (0, 1e30], got " + std::to_string(prior));
  }
  if (pairs.shape(0) < 1 || pairs.shape(1) < 1)
    throw py::value_error("pairs: M and S must be >= 1");
  const ConstI32Map pmap(pairs.data(), pairs.shape(0) * pairs.shape(1), 4);
  const Eigen::Map<const RowMajorD> wmap(warps.data(), warps.shape(0), 6);
  py::gil_scoped_release release;
  return ferns::train(u8_map(tmpl), i32_map(kp, 2), pmap, static_cast<int>(pairs.shape(1)), wmap,
                      patch_radius, box_radius, static_cast<float>(prior),
                      static_cast<std::uint8_t>(background));
}

py::dict classify(const ferns::Model& model, const py::object& im_o, const py::object& kp_o) {
  auto im = require<std::uint8_t>(im_o, "image", {-1, -1});
  auto kp = require<std::int32_t>(kp_o, "keypoints", {-1, 2});
  std::vector<ferns::Match> res;
  {
    py::gil_scoped_release release;
    res = ferns::classify(model, u8_map(im), i32_map(kp, 2));
  }
  const auto n = static_cast<py::ssize_t>(res.size());
  py::array_t<std::int32_t> cls(n);
  py::array_t<float> score(n), margin(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    cls.mutable_at(i) = res[i].cls;
    score.mutable_at(i) = res[i].score;
    margin.mutable_at(i) = res[i].margin;
  }
  py::dict out;
  out["cls"] = cls;
  out["score"] = score;
  out["margin"] = margin;
  return out;
}

template <typename T>
py::array_t<T> vec_array(const std::vector<T>& v, std::initializer_list<py::ssize_t> shape) {
  py::array_t<T> out{std::vector<py::ssize_t>(shape)};
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

}  // namespace

void expose_ferns(py::module_& m) {
  py::class_<ferns::Model>(m, "FernsModel",
                           "Trained random ferns (Ozuysal et al., TPAMI 2010); see "
                           "cpp/include/camproj/ferns.hpp.")
      .def_readonly("n_ferns", &ferns::Model::n_ferns)
      .def_readonly("depth", &ferns::Model::depth)
      .def_readonly("n_classes", &ferns::Model::n_classes)
      .def_readonly("patch_radius", &ferns::Model::patch_radius)
      .def_readonly("box_radius", &ferns::Model::box_radius)
      .def_property_readonly(
          "counts",
          [](const ferns::Model& md) {
            return vec_array(md.counts, {md.n_ferns, py::ssize_t{1} << md.depth, md.n_classes});
          })
      .def_property_readonly(
          "log_prob",
          [](const ferns::Model& md) {
            return vec_array(md.log_prob, {md.n_ferns, py::ssize_t{1} << md.depth, md.n_classes});
          })
      .def_property_readonly(
          "class_samples",
          [](const ferns::Model& md) { return vec_array(md.class_samples, {md.n_classes}); })
      .def_property_readonly("keypoints", [](const ferns::Model& md) {
        py::array_t<std::int32_t> out(
            {static_cast<py::ssize_t>(md.keypoints.rows()), py::ssize_t{2}});
        std::copy(md.keypoints.data(), md.keypoints.data() + md.keypoints.size(),
                  out.mutable_data());
        return out;
      });
  m.def("ferns_train", &train, py::arg("template"), py::arg("keypoints"), py::arg("pairs"),
        py::arg("warps"), py::kw_only(), py::arg("patch_radius") = 15, py::arg("box_radius") = 2,
        py::arg("prior") = 1.0, py::arg("background") = 0,
        "Train M ferns of S box-smoothed intensity comparisons (pairs: M x S x 4 int32) on "
        "the template's keypoints (C x 2 int32, x y) seen under the affine warps (W x 2 x 3).");
  m.def("ferns_classify", &classify, py::arg("model"), py::arg("image"), py::arg("keypoints"),
        "Class (template keypoint, -1 outside), score and margin of each query keypoint.");
  m.def(
      "ferns_warp",
      [](const py::object& tmpl_o, const py::object& A_o, int background) {
        auto tmpl = require<std::uint8_t>(tmpl_o, "template", {-1, -1});
        auto A = require<double>(A_o, "A", {2, 3});
        if (background < 0 || background > 255) {
          throw py::value_error("background: must be in [0, 255]");
        }
        Eigen::Matrix<double, 2, 3> Am;
        Am << A.at(0, 0), A.at(0, 1), A.at(0, 2), A.at(1, 0), A.at(1, 1), A.at(1, 2);
        // the kernel's own check says "warps" (its name in training): here the map is A
        if (!Am.allFinite() || !(std::abs(Am(0, 0) * Am(1, 1) - Am(0, 1) * Am(1, 0)) > 1e-12)) {
          throw py::value_error("A: must be finite and invertible (|det| > 1e-12)");
        }
        const RowMajorU8 w = ferns::warp(u8_map(tmpl), Am, static_cast<std::uint8_t>(background));
        py::array_t<std::uint8_t> out(
            {static_cast<py::ssize_t>(w.rows()), static_cast<py::ssize_t>(w.cols())});
        std::copy(w.data(), w.data() + w.size(), out.mutable_data());
        return out;
      },
      py::arg("template"), py::arg("A"), py::arg("background") = 0,
      "The training warp: the template seen through the affine map A (template -> image).");
}

}  // namespace camproj::bindings
