// Bindings of camproj/track.hpp: camproj._core.arrow_features, klt_track.
// Seed §4.3 (arrow features from the difference image, Hough segments meeting at a) and
// §5.3 (the four points tracked by KLT).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <stdexcept>
#include <string>

#include "camproj/track.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using DArray = py::array_t<double, py::array::c_style>;
using BArray = py::array_t<bool, py::array::c_style>;

DArray point(const Eigen::Vector2d& v) {
  DArray a(2);
  a.mutable_data()[0] = v.x();
  a.mutable_data()[1] = v.y();
  return a;
}

py::dict arrow_features(const py::object& diff_o, int threshold, double band, int min_votes,
                        double min_length, int max_gap, int theta_bins) {
  auto diff = require<std::uint8_t>(diff_o, "diff", {-1, -1});
  track::ArrowParams p;
  p.threshold = threshold;
  p.band = band;
  p.min_votes = min_votes;
  p.min_length = min_length;
  p.max_gap = max_gap;
  p.theta_bins = theta_bins;
  const int H = static_cast<int>(diff.shape(0)), W = static_cast<int>(diff.shape(1));
  track::ArrowFeatures f;
  try {
    py::gil_scoped_release release;
    f = track::arrow_features(diff.data(), H, W, p);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
  DArray segs({3, 2, 2});
  double* s = segs.mutable_data();
  const Eigen::Vector2d* ends[3] = {&f.b, &f.c, &f.d};
  for (int i = 0; i < 3; ++i) {
    s[4 * i + 0] = f.a.x();
    s[4 * i + 1] = f.a.y();
    s[4 * i + 2] = ends[i]->x();
    s[4 * i + 3] = ends[i]->y();
  }
  py::dict d;
  d["a"] = point(f.a);
  d["b"] = point(f.b);
  d["c"] = point(f.c);
  d["d"] = point(f.d);
  d["segments"] = segs;
  d["ok"] = f.ok;
  d["reason"] = f.reason;
  return d;
}

py::tuple klt_track(const py::object& prev_o, const py::object& next_o, const py::object& points_o,
                    int window, int levels, int iterations, double epsilon, double min_eigen) {
  auto prev = require<std::uint8_t>(prev_o, "prev", {-1, -1});
  auto next = require<std::uint8_t>(next_o, "next", {prev.shape(0), prev.shape(1)});
  auto pts = require<double>(points_o, "points", {-1, 2});
  track::KltParams p;
  p.window = window;
  p.levels = levels;
  p.iterations = iterations;
  p.epsilon = epsilon;
  p.min_eigen = min_eigen;
  const auto n = pts.shape(0);
  DArray out({n, static_cast<py::ssize_t>(2)});
  BArray status(n);
  DArray err(n);
  try {
    py::gil_scoped_release release;
    track::klt_track(prev.data(), next.data(), static_cast<int>(prev.shape(0)),
                     static_cast<int>(prev.shape(1)), pts.data(), static_cast<int>(n), p,
                     out.mutable_data(), status.mutable_data(), err.mutable_data());
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
  return py::make_tuple(out, status, err);
}

}  // namespace

void expose_track(py::module_& m) {
  m.def("arrow_features", &arrow_features, py::arg("diff"), py::kw_only(),
        py::arg("threshold") = 40, py::arg("band") = 3.0, py::arg("min_votes") = 30,
        py::arg("min_length") = 15.0, py::arg("max_gap") = 3, py::arg("theta_bins") = 180,
        R"doc(The four points a, b, c, d of the projected arrow (seed §4.3).

diff: (H, W) uint8, |image with the arrow - image with the projector blanked| (grey).
Pixels >= threshold are voted into a Hough accumulator (theta_bins angles, 1 px rho);
the three strongest segments (TLS-refined, longest run with gaps <= max_gap, >= min_length
px, >= min_votes votes) meet at a (least-squares intersection); b ends the shaft (the
segment bisecting the other two); c is the head end with (b - a) x (c - a) < 0 in image
coordinates (x right, y down), design.arrow_segments' c for a camera above the table.
Returns dict(a, b, c, d: (2,) float64, segments (3, 2, 2) [[a,b],[a,c],[a,d]], ok, reason);
a failed detection has ok False, NaN points and a reason. See camproj/track.hpp.)doc");
  m.def("klt_track", &klt_track, py::arg("prev"), py::arg("next"), py::arg("points"), py::kw_only(),
        py::arg("window") = 21, py::arg("levels") = 3, py::arg("iterations") = 20,
        py::arg("epsilon") = 0.01, py::arg("min_eigen") = 1e-2,
        R"doc(Pyramidal Lucas-Kanade (Bouguet) of points (N, 2) float64 (x, y) (seed §5.3).

prev, next: (H, W) uint8. Pyramids of levels + 1 images (5x5 binomial pyrDown) built in the
call; bilinear sampling with replicated border; central-difference gradients. Returns
(points (N, 2), status (N,) bool, error (N,) mean |A - B| over the window). A point is lost
(status False, error NaN) when it leaves the image or lambda_min(G) / window^2 < min_eigen;
a non-finite point, or one far outside the image (1e300 included), is lost as given.
window odd in [3, 127], levels in [0, 10], iterations in [1, 1000]; ValueError otherwise.
See camproj/track.hpp.)doc");
}

}  // namespace camproj::bindings
