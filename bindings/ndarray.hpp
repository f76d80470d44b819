// Argument checks shared by every expose_*.cpp: numpy arrays reach the C++ core only
// with the expected dtype, rank, shape and C-contiguous layout, so that Eigen maps over
// their buffers without copies. Anything else raises TypeError or ValueError, its message
// starting with the argument's name. The policy (docs/reliability.md):
// - a non-contiguous view is refused (ValueError), never copied silently: the caller
//   decides whether the copy is worth it (numpy.ascontiguousarray);
// - a read-only array is fine as an input, refused as an output (``writable``);
// - every axis is at most kMaxExtent long (the kernels index with int; an empty array may
//   otherwise carry any extent, e.g. shape (0, 2**40));
// - empty arrays, non-finite values and out-of-range scalars are checked by the kernels
//   themselves (cpp/src/, std::invalid_argument -> ValueError), which must be safe without
//   this layer.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <initializer_list>
#include <string>

#include "camproj/image.hpp"

namespace camproj::bindings {

namespace py = pybind11;

template <typename T>
const char* dtype_name() {
  if constexpr (std::is_same_v<T, float>) return "float32";
  if constexpr (std::is_same_v<T, double>) return "float64";
  if constexpr (std::is_same_v<T, std::uint8_t>) return "uint8";
  if constexpr (std::is_same_v<T, std::uint16_t>) return "uint16";
  if constexpr (std::is_same_v<T, std::int32_t>) return "int32";
  if constexpr (std::is_same_v<T, std::int64_t>) return "int64";
  return "?";
}

/// The longest axis an array argument may have (2^28): far above any image or point list,
/// low enough that an extent and the kernels' arithmetic on it (3 W, 2 W + 2) fit an int.
constexpr py::ssize_t kMaxExtent = py::ssize_t{1} << 28;

inline std::string shape_string(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    s += std::to_string(a.shape(i));
    if (i + 1 < a.ndim() || a.ndim() == 1) s += ",";
  }
  return s + ")";
}

/// Returns `obj` as a C-contiguous array of T without copying.
/// `shape` lists the expected extent of each axis; -1 accepts any extent.
/// Raises TypeError for a non-array or a wrong dtype, ValueError for a wrong rank,
/// shape or layout, and for a read-only array when `writable` is set.
template <typename T>
py::array_t<T, py::array::c_style> require(const py::handle& obj, const char* name,
                                           std::initializer_list<py::ssize_t> shape,
                                           bool writable = false) {
  if (!py::isinstance<py::array>(obj)) {
    throw py::type_error(std::string(name) + ": expected a numpy.ndarray of " + dtype_name<T>() +
                         ", got " + std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  auto a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<T>())) {
    throw py::type_error(std::string(name) + ": expected dtype " + dtype_name<T>() + ", got " +
                         std::string(py::str(a.dtype())));
  }
  if (a.ndim() != static_cast<py::ssize_t>(shape.size())) {
    throw py::value_error(std::string(name) + ": expected " + std::to_string(shape.size()) +
                          " dimensions, got shape " + shape_string(a));
  }
  py::ssize_t axis = 0;
  for (py::ssize_t extent : shape) {
    if (extent >= 0 && a.shape(axis) != extent) {
      throw py::value_error(std::string(name) + ": axis " + std::to_string(axis) +
                            " must have length " + std::to_string(extent) + ", got shape " +
                            shape_string(a));
    }
    ++axis;
  }
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    if (a.shape(i) > kMaxExtent) {
      throw py::value_error(std::string(name) + ": axis " + std::to_string(i) + " is longer than " +
                            std::to_string(kMaxExtent) + ", got shape " + shape_string(a));
    }
  }
  if (!(a.flags() & py::array::c_style)) {
    throw py::value_error(std::string(name) +
                          ": array must be C-contiguous (use numpy.ascontiguousarray)");
  }
  if (writable && !a.writeable()) {
    throw py::value_error(std::string(name) + ": array must be writable");
  }
  return py::reinterpret_borrow<py::array_t<T, py::array::c_style>>(a);
}

// A depth map in, a depth map of the same shape out: validates `depth_m` (float32, H x W,
// C-contiguous), allocates the output, and runs `kernel(ConstFMap in, FMap out)` with the GIL
// released. The filters of recorded depth (flying pixels, hole filling) share this shape.
template <typename Kernel>
py::array_t<float> depth_to_depth(const py::handle& depth_o, Kernel&& kernel) {
  auto depth = require<float>(depth_o, "depth_m", {-1, -1});
  const auto H = depth.shape(0), W = depth.shape(1);
  py::array_t<float> out({H, W});
  const ConstFMap dmap(depth.data(), H, W);
  FMap omap(out.mutable_data(), H, W);
  {
    py::gil_scoped_release release;
    kernel(dmap, omap);
  }
  return out;
}

}  // namespace camproj::bindings
