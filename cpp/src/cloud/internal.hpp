// Private to the core: the helpers the point-cloud sources (cpp/src/cloud/*.cpp) and
// camproj::separate share. The kernels themselves are declared in camproj/cloud.hpp.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "camproj/cloud.hpp"

namespace camproj::cloud::detail {

inline constexpr float kFloatMax = std::numeric_limits<float>::max();
inline constexpr float kFloatInf = std::numeric_limits<float>::infinity();

/// Throws std::invalid_argument(msg): the bindings turn it into a ValueError.
[[noreturn]] inline void fail(const std::string& msg) { throw std::invalid_argument(msg); }

/// A depth is valid when finite and > 0.
inline bool valid_depth(float z) { return z > 0.f && z <= std::numeric_limits<float>::max(); }

struct Pinhole {
  double fx, fy, cx, cy;
};

/// K's focal lengths and centre; throws std::invalid_argument unless K is a finite pinhole
/// matrix with fx, fy > 0.
Pinhole check_pinhole(const Eigen::Matrix3d& K);

/// Throws std::invalid_argument unless plane = [N_π, d] is finite, |N_π| = 1 and d > 0.
void check_plane(const Eigen::Vector4d& plane);

/// Per-column (or per-row) back-projection constants float(scale * (i - c) / f + offset),
/// i = 0..count-1, computed in double and rounded to float once.
std::vector<float> ray_coefficients(Eigen::Index count, double c, double f, double scale,
                                    double offset);

}  // namespace camproj::cloud::detail

// The point-cloud sources (namespace camproj::cloud) use these unqualified.
namespace camproj::cloud {

using detail::check_pinhole;
using detail::check_plane;
using detail::fail;
using detail::kFloatInf;
using detail::kFloatMax;
using detail::Pinhole;
using detail::ray_coefficients;
using detail::valid_depth;

}  // namespace camproj::cloud
