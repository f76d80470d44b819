// Point-cloud kernels: the checks and ray constants that every step and camproj::separate
// share (declared in cloud/internal.hpp). Seed §3.2 (table plane π, the back-projection of
// the Kinect's pixels); the conventions are documented in camproj/cloud.hpp.
#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "cloud/internal.hpp"

namespace camproj::cloud::detail {

Pinhole check_pinhole(const Eigen::Matrix3d& K) {
  if (!K.allFinite()) fail("K: must be finite");
  if (K(0, 1) != 0.0 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    fail("K: must be a pinhole matrix [[fx,0,cx],[0,fy,cy],[0,0,1]]");
  }
  if (!(K(0, 0) > 0.0 && K(1, 1) > 0.0)) fail("K: fx and fy must be > 0");
  return {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
}

void check_plane(const Eigen::Vector4d& plane) {
  if (!plane.allFinite()) fail("plane: must be finite");
  const double norm = plane.head<3>().norm();
  if (!(std::fabs(norm - 1.0) <= kUnitTolerance)) {
    fail("plane: the normal [nx, ny, nz] must be a unit vector, got norm " + std::to_string(norm));
  }
  if (!(plane(3) > 0.0)) {
    fail("plane: d must be > 0 (the normal points toward the camera side; flip the plane)");
  }
}

std::vector<float> ray_coefficients(Eigen::Index count, double c, double f, double scale,
                                    double offset) {
  std::vector<float> out(static_cast<std::size_t>(count));
  for (Eigen::Index i = 0; i < count; ++i) {
    const double a = (static_cast<double>(i) - c) / f;
    out[static_cast<std::size_t>(i)] = static_cast<float>(scale * a + offset);
  }
  return out;
}

}  // namespace camproj::cloud::detail
