// Bindings of camproj/vocab.hpp: camproj._core.VocabTree and camproj._core.VocabDatabase.
// Vocabulary tree (Nister and Stewenius, CVPR 2006) for seed 003 §III-B template retrieval.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <string>

#include "camproj/vocab.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using vocab::ConstDescMap;

ConstDescMap desc_map(const py::array_t<float, py::array::c_style>& a) {
  return ConstDescMap(a.data(), a.shape(0), a.shape(1));
}

template <typename T>
py::array_t<T> to_array(const std::vector<T>& v) {
  py::array_t<T> out(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), out.mutable_data());
  return out;
}

vocab::Tree build(const py::object& desc_o, int branching, int levels, int iterations,
                  std::uint64_t seed) {
  auto desc = require<float>(desc_o, "descriptors", {-1, -1});
  vocab::TreeParams p{branching, levels, iterations, seed};
  py::gil_scoped_release release;
  return vocab::build_tree(desc_map(desc), p);
}

py::array_t<std::int32_t> quantize(const vocab::Tree& t, const py::object& desc_o) {
  auto desc = require<float>(desc_o, "descriptors", {-1, t.dim});
  RowMajorI32 path;
  {
    py::gil_scoped_release release;
    path = t.quantize(desc_map(desc));
  }
  py::array_t<std::int32_t> out(
      {static_cast<py::ssize_t>(path.rows()), static_cast<py::ssize_t>(path.cols())});
  std::copy(path.data(), path.data() + path.size(), out.mutable_data());
  return out;
}

py::tuple query(const vocab::Database& db, const py::object& desc_o, int top_k) {
  auto desc = require<float>(desc_o, "descriptors", {-1, db.tree().dim});
  std::vector<vocab::Hit> hits;
  {
    py::gil_scoped_release release;
    hits = db.query(desc_map(desc), top_k);
  }
  py::array_t<std::int32_t> docs(static_cast<py::ssize_t>(hits.size()));
  py::array_t<double> dist(static_cast<py::ssize_t>(hits.size()));
  for (std::size_t i = 0; i < hits.size(); ++i) {
    docs.mutable_at(i) = hits[i].doc;
    dist.mutable_at(i) = hits[i].distance;
  }
  return py::make_tuple(docs, dist);
}

}  // namespace

void expose_vocab(py::module_& m) {
  py::class_<vocab::Tree>(m, "VocabTree",
                          "Vocabulary tree by hierarchical k-means (Nister and Stewenius, CVPR "
                          "2006); see cpp/include/camproj/vocab.hpp for the exact algorithm.")
      .def_static("build", &build, py::arg("descriptors"), py::kw_only(), py::arg("branching") = 10,
                  py::arg("levels") = 5, py::arg("iterations") = 10, py::arg("seed") = 0,
                  "Build from N x D float32 descriptors: k-means++ then `iterations` Lloyd "
                  "steps per node, splitmix64 draws seeded per node.")
      .def_readonly("dim", &vocab::Tree::dim)
      .def_readonly("branching", &vocab::Tree::branching)
      .def_readonly("levels", &vocab::Tree::levels)
      .def_property_readonly("n_nodes", &vocab::Tree::n_nodes)
      .def_property_readonly(
          "centres",
          [](const vocab::Tree& t) {
            py::array_t<double> out({static_cast<py::ssize_t>(t.centres.rows()),
                                     static_cast<py::ssize_t>(t.centres.cols())});
            std::copy(t.centres.data(), t.centres.data() + t.centres.size(), out.mutable_data());
            return out;
          })
      .def_property_readonly("first", [](const vocab::Tree& t) { return to_array(t.first); })
      .def_property_readonly("count", [](const vocab::Tree& t) { return to_array(t.count); })
      .def_property_readonly("depth", [](const vocab::Tree& t) { return to_array(t.depth); })
      .def("quantize", &quantize, py::arg("descriptors"),
           "Path below the root of each descriptor: n x levels int32 node ids, -1 padded.");

  py::class_<vocab::Database>(m, "VocabDatabase",
                              "TF-IDF document database over a vocabulary tree, L1 scoring "
                              "by inverted files (Nister and Stewenius, CVPR 2006, Sec. 4).")
      .def(py::init<vocab::Tree>(), py::arg("tree"))
      .def_property_readonly("tree", &vocab::Database::tree)
      .def_property_readonly("n_docs", &vocab::Database::n_docs)
      .def_property_readonly("finalized", &vocab::Database::finalized)
      .def_property_readonly("weights",
                             [](const vocab::Database& db) { return to_array(db.weights()); })
      .def(
          "add",
          [](vocab::Database& db, const py::object& desc_o) {
            auto desc = require<float>(desc_o, "descriptors", {-1, db.tree().dim});
            return db.add(desc_map(desc));
          },
          py::arg("descriptors"), "Add one document; returns its id.")
      .def("finalize", &vocab::Database::finalize,
           "Weights w_i = ln(N / N_i), document vectors, inverted files.")
      .def("query", &query, py::arg("descriptors"), py::arg("top_k") = 5,
           "(docs int32, distances float64): the top_k documents by L1 distance in [0, 2].")
      .def(
          "vector",
          [](const vocab::Database& db, const py::object& desc_o) {
            auto desc = require<float>(desc_o, "descriptors", {-1, db.tree().dim});
            const auto v = db.vector(desc_map(desc));
            py::array_t<std::int32_t> nodes(static_cast<py::ssize_t>(v.size()));
            py::array_t<double> vals(static_cast<py::ssize_t>(v.size()));
            for (std::size_t i = 0; i < v.size(); ++i) {
              nodes.mutable_at(i) = v[i].first;
              vals.mutable_at(i) = v[i].second;
            }
            return py::make_tuple(nodes, vals);
          },
          py::arg("descriptors"), "(nodes, values): the L1-normalised TF-IDF vector.")
      .def(
          "doc_vector",
          [](const vocab::Database& db, std::int32_t doc) {
            const Eigen::VectorXd v = db.doc_vector(doc);
            py::array_t<double> out(v.size());
            std::copy(v.data(), v.data() + v.size(), out.mutable_data());
            return out;
          },
          py::arg("doc"), "Dense TF-IDF vector (n_nodes) of a document.")
      .def("save", &vocab::Database::save, py::arg("path"))
      .def_static("load", &vocab::Database::load, py::arg("path"),
                  "Load a file written by save(); ValueError names what is wrong with a "
                  "malformed one.");
}

}  // namespace camproj::bindings
