// A small analytic RGB-D scene for the C++ tests: a Kinect-like pinhole camera 0.6 m above a
// table, its optical axis 35° below the table plane, and axis-aligned boxes standing on the
// table. Depth by ray casting (double), so every test knows the truth it checks against.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "camproj/image.hpp"

namespace camproj::testing {

/// A box on the table: centre (x, y) in the table frame, metres; size (sx, sy, height).
struct Box {
  double x, y, sx, sy, height;
};

struct Scene {
  int W = 640, H = 480;
  Eigen::Matrix3d K;
  Eigen::Vector4d plane;      ///< [N, d], N toward the camera, d = camera height (m)
  Eigen::Matrix4d T_w_table;  ///< table frame in the camera frame
  std::vector<Box> boxes;
  camproj::RowMajorF depth_m;  ///< H x W, metres
  camproj::RowMajorI32 hit;    ///< H x W: 0 table, i + 1 for boxes[i], -1 nothing

  /// Height above the table of the camera-frame point X.
  double height(const Eigen::Vector3d& X) const { return plane.head<3>().dot(X) + plane(3); }
};

/// The scene with the given boxes (table-frame axis-aligned, standing on the table).
inline Scene make_scene(const std::vector<Box>& boxes, double tilt_deg = 35.0,
                        double camera_height_m = 0.6) {
  Scene s;
  s.K << 525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0;
  const double th = tilt_deg * 3.141592653589793 / 180.0;
  const Eigen::Vector3d ez(0.0, -std::cos(th), -std::sin(th));  // table normal, camera frame
  const Eigen::Vector3d ex(1.0, 0.0, 0.0);
  const Eigen::Vector3d ey = ez.cross(ex);
  s.plane << ez, camera_height_m;
  // The table-frame origin: where the optical axis meets the table.
  const Eigen::Vector3d t(0.0, 0.0, camera_height_m / std::sin(th));
  s.T_w_table.setIdentity();
  s.T_w_table.block<3, 1>(0, 0) = ex;
  s.T_w_table.block<3, 1>(0, 1) = ey;
  s.T_w_table.block<3, 1>(0, 2) = ez;
  s.T_w_table.block<3, 1>(0, 3) = t;
  s.boxes = boxes;
  const Eigen::Matrix3d R = s.T_w_table.topLeftCorner<3, 3>();
  const Eigen::Vector3d o = -R.transpose() * t;  // camera centre, table frame
  s.depth_m.setZero(s.H, s.W);
  s.hit.setConstant(s.H, s.W, -1);
  for (int v = 0; v < s.H; ++v) {
    for (int u = 0; u < s.W; ++u) {
      const Eigen::Vector3d r((u - s.K(0, 2)) / s.K(0, 0), (v - s.K(1, 2)) / s.K(1, 1), 1.0);
      double best = std::numeric_limits<double>::infinity();
      int id = -1;
      const double nr = ez.dot(r);
      if (nr < 0.0) {
        best = -camera_height_m / nr;  // N·(z r) + d = 0
        id = 0;
      }
      const Eigen::Vector3d dir = R.transpose() * r;  // per unit of camera z
      for (std::size_t i = 0; i < boxes.size(); ++i) {
        const Box& b = boxes[i];
        const double lo[3] = {b.x - b.sx / 2, b.y - b.sy / 2, 0.0};
        const double hi[3] = {b.x + b.sx / 2, b.y + b.sy / 2, b.height};
        double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
        for (int a = 0; a < 3; ++a) {  // slab method
          if (std::fabs(dir(a)) < 1e-15) {
            if (o(a) < lo[a] || o(a) > hi[a]) t0 = t1 + 1.0;
            continue;
          }
          double ta = (lo[a] - o(a)) / dir(a), tb = (hi[a] - o(a)) / dir(a);
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta);
          t1 = std::min(t1, tb);
        }
        if (t0 <= t1 && t0 > 0.0 && t0 < best) {
          best = t0;
          id = static_cast<int>(i) + 1;
        }
      }
      if (id >= 0) {
        s.depth_m(v, u) = static_cast<float>(best);
        s.hit(v, u) = id;
      }
    }
  }
  return s;
}

/// A deterministic generator for test noise (splitmix64 to a double in [0, 1)).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  double uniform() {
    state_ += 0x9E3779B97F4A7C15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
  }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::uint64_t state_;
};

}  // namespace camproj::testing
