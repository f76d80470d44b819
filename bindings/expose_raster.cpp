// Bindings of camproj/raster.hpp: camproj._core.project_to_projector, draw_segments.
// Seed §3.4: designed vertices mapped into the projector, M_pi = [R_p T_p; 0 1] M_ci,
// m_pi = M_pi / Z_pi; "a bitmap is generated with a black background and white line
// segments with the desired end points".
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>

#include "camproj/raster.hpp"
#include "ndarray.hpp"

namespace camproj::bindings {

namespace {

using DArray = py::array_t<double, py::array::c_style>;

py::array project_to_projector(const py::object& points_o, const py::object& T_o,
                               const py::object& K_o) {
  auto points = require<double>(points_o, "points_w", {-1, 3});
  auto T = require<double>(T_o, "T_p_w", {4, 4});
  auto K = require<double>(K_o, "K_p", {3, 3});
  const py::ssize_t n = points.shape(0);
  DArray pixels({n, py::ssize_t{2}});
  const raster::ConstPointsMap points_m(points.data(), n, 3);
  raster::PixelsMap pixels_m(pixels.mutable_data(), n, 2);
  const Eigen::Matrix4d Tm =
      Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(T.data());
  const Eigen::Matrix3d Km =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K.data());
  {
    // std::invalid_argument (-> ValueError) may be thrown in here; the GIL is taken back
    // while the exception unwinds.
    py::gil_scoped_release release;
    raster::project_to_projector(points_m, Tm, Km, pixels_m);
  }
  return pixels;
}

py::object draw_segments(const py::object& bitmap_o, const py::object& segments_o,
                         const py::object& widths_o) {
  auto bitmap = require<std::uint8_t>(bitmap_o, "bitmap", {-1, -1}, /*writable=*/true);
  auto segments = require<double>(segments_o, "segments_px", {-1, 2, 2});
  const py::ssize_t m = segments.shape(0);
  auto widths = require<double>(widths_o, "widths_px", {m});
  raster::U8Map bitmap_m(bitmap.mutable_data(), bitmap.shape(0), bitmap.shape(1));
  const raster::ConstSegmentsMap segments_m(segments.data(), m, 4);
  const raster::ConstVectorDMap widths_m(widths.data(), m);
  {
    py::gil_scoped_release release;
    raster::draw_segments(bitmap_m, segments_m, widths_m);
  }
  return bitmap_o;
}

}  // namespace

void expose_raster(py::module_& m) {
  using namespace pybind11::literals;
  m.def("project_to_projector", &project_to_projector,
        R"doc(Projector pixels of Kinect-frame points (seed §3.4, M_pi = [R_p T_p; 0 1] M_ci,
m_pi = M_pi / Z_pi, then the projector's intrinsics).

Per point: (x, y, z) = T_p_w[:3, :3] X + T_p_w[:3, 3]; u = fx x / z + s y / z + cx,
v = fy y / z + cy, with K_p = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]; (NaN, NaN) for points
at or behind the projector's centre (z <= 1e-9, or z NaN). No lens distortion.

Arguments: points_w (N,3) float64; T_p_w (4,4) float64, p_p = T_p_w p_w, finite, last row
[0, 0, 0, 1]; K_p (3,3) float64, finite, fx > 0, fy > 0.

Returns (N,2) float64 pixels (u, v), pixel centres at integers. Agrees with
camproj.reference.raster.project_to_projector to rounding. Raises TypeError for a wrong
dtype, ValueError for a wrong shape or layout, a bad T_p_w or K_p.)doc",
        "points_w"_a, "T_p_w"_a, "K_p"_a);

  m.def("draw_segments", &draw_segments,
        R"doc(Draw white anti-aliased segments into a black-background bitmap, in place (seed §3.4,
"a bitmap is generated with a black background and white line segments").

Segment i runs from segments_px[i, 0] to segments_px[i, 1], (u, v) pixel coordinates with
pixel centres at integers, with full stroke width widths_px[i]. A pixel's coverage is
clip(w/2 + 0.5 - dist, 0, 1), dist its centre's distance to the segment (a capsule with a
one-pixel linear ramp; a negative width counts as 0); the bitmap keeps the maximum of its
value and floor(255 coverage + 0.5). Segments with a non-finite endpoint or width are
skipped; parts outside the bitmap are clipped. Bit-identical to
camproj.reference.raster.draw_segments; only the pixels near each segment are visited.

Arguments: bitmap (H,W) uint8, writable, C-contiguous; segments_px (M,2,2) float64;
widths_px (M,) float64.

Returns bitmap. Raises TypeError for a wrong dtype, ValueError for a wrong shape or layout
or a read-only bitmap.)doc",
        "bitmap"_a, "segments_px"_a, "widths_px"_a);
}

}  // namespace camproj::bindings
