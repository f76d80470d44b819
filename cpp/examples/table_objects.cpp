// The C++ core without Python: the perception steps of seed §3.2-3.4 on a synthetic depth
// frame. A Kinect-like camera 0.6 m above a table (optical axis 35° below it) sees one box;
// the example finds the table plane from depth alone (camproj::plane), removes the table
// and the background (camproj::cloud step 1), segments the regions (step 2), takes their
// points (step 3) and prints each object's frame (step 4).
//
//   build/ctest/cpp/examples/table_objects
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "camproj/cloud.hpp"
#include "camproj/plane.hpp"

namespace cloud = camproj::cloud;

int main() {
  const int W = 640, H = 480;
  Eigen::Matrix3d K;
  K << 525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0;
  // The table plane, N toward the camera, and a 10 x 6 x 8 cm box standing on it, 1.05 m
  // along the optical axis (the box in table coordinates: x right, y away, z up).
  const double tilt = 35.0 * 3.141592653589793 / 180.0, height_m = 0.6;
  const Eigen::Vector3d N(0.0, -std::cos(tilt), -std::sin(tilt));
  const Eigen::Vector3d ex(1.0, 0.0, 0.0), ey = N.cross(ex);
  const Eigen::Vector3d origin(0.0, 0.0, height_m / std::sin(tilt));
  Eigen::Matrix3d R;
  R << ex, ey, N;
  const double lo[3] = {-0.05, -0.03, 0.0}, hi[3] = {0.05, 0.03, 0.08};
  camproj::RowMajorF depth(H, W);
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const Eigen::Vector3d r((u - K(0, 2)) / K(0, 0), (v - K(1, 2)) / K(1, 1), 1.0);
      double z = N.dot(r) < 0.0 ? -height_m / N.dot(r) : 0.0;  // the table
      const Eigen::Vector3d o = -R.transpose() * origin, d = R.transpose() * r;
      double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {  // the box, by slabs
        double ta = (lo[a] - o(a)) / d(a), tb = (hi[a] - o(a)) / d(a);
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
      }
      if (t0 <= t1 && t0 > 0.0 && (z == 0.0 || t0 < z)) z = t0;
      depth(v, u) = static_cast<float>(z);
    }
  }
  const cloud::ConstFMap depth_m(depth.data(), H, W);

  // §3.2: the table plane, here from depth alone.
  const camproj::plane::PlaneFit fit = camproj::plane::fit_support_plane(depth_m, K, {});
  if (!fit.found) {
    std::puts("no support plane");
    return 1;
  }
  std::printf("plane: N = (%.4f, %.4f, %.4f), d = %.4f m, rms %.2e m over %lld px\n", fit.plane(0),
              fit.plane(1), fit.plane(2), fit.plane(3), fit.rms_m,
              static_cast<long long>(fit.inliers));

  // The table frame of the fitted plane: z = N, origin where the optical axis meets it.
  const Eigen::Vector3d n = fit.plane.head<3>();
  const Eigen::Vector3d x = (Eigen::Vector3d::UnitX() - n.x() * n).normalized();
  Eigen::Matrix4d T_w_table = Eigen::Matrix4d::Identity();
  T_w_table.block<3, 1>(0, 0) = x;
  T_w_table.block<3, 1>(0, 1) = n.cross(x);
  T_w_table.block<3, 1>(0, 2) = n;
  T_w_table.block<3, 1>(0, 3) = Eigen::Vector3d(0.0, 0.0, -fit.plane(3) / n.z());

  // §3.3: table and background removal, then the regions (every block salient here).
  camproj::RowMajorF raw(H, W), table_removed(H, W), bg(H, W);
  cloud::preprocess_disparity(depth_m, K, fit.plane, T_w_table, {}, cloud::FMap(raw.data(), H, W),
                              cloud::FMap(table_removed.data(), H, W),
                              cloud::FMap(bg.data(), H, W));
  const camproj::RowMajorU8 mask = camproj::RowMajorU8::Ones(H / 4, W / 4);
  camproj::RowMajorI32 labels(H, W);
  const int n_regions = cloud::segment_regions(cloud::ConstU8Map(mask.data(), H / 4, W / 4),
                                               cloud::ConstFMap(bg.data(), H, W), 150,
                                               cloud::I32Map(labels.data(), H, W));

  // §3.4: the points of each region and its object frame.
  cloud::VectorI64 offsets(n_regions + 1);
  cloud::RegionScan scan;
  cloud::scan_region_points(depth_m, K, cloud::ConstI32Map(labels.data(), H, W), n_regions,
                            cloud::I64Map(offsets.data(), n_regions + 1), scan);
  cloud::PointsF points(offsets(n_regions), 3);
  cloud::fill_region_points(cloud::ConstI64Map(offsets.data(), n_regions + 1), scan,
                            cloud::PointsMap(points.data(), points.rows(), 3));
  const int m = n_regions;
  camproj::RowMajorD mean(m, 3), axes(m, 9), eig(m, 3), p_pi(m, 3), x1(m, 3), x2(m, 3), w(m, 3),
      wp(m, 3), extent(m, 3);
  cloud::VectorI64 inliers(m);
  cloud::VectorB valid(m);
  cloud::ObjectFramesOut out{cloud::DMap(mean.data(), m, 3),   cloud::DMap(axes.data(), m, 9),
                             cloud::DMap(eig.data(), m, 3),    cloud::DMap(p_pi.data(), m, 3),
                             cloud::DMap(x1.data(), m, 3),     cloud::DMap(x2.data(), m, 3),
                             cloud::DMap(w.data(), m, 3),      cloud::DMap(wp.data(), m, 3),
                             cloud::DMap(extent.data(), m, 3), cloud::I64Map(inliers.data(), m),
                             cloud::BMap(valid.data(), m)};
  cloud::object_frames(cloud::ConstPointsMap(points.data(), points.rows(), 3),
                       cloud::ConstI64Map(offsets.data(), m + 1), fit.plane, {}, out);
  std::printf("objects: %d\n", m);
  for (int i = 0; i < m; ++i) {
    std::printf(
        "  object %d: %lld points (%lld inliers), p_pi = (%.3f, %.3f, %.3f) m, extent = "
        "(%.3f, %.3f, %.3f) m, w = (%.3f, %.3f, %.3f)\n",
        i + 1, static_cast<long long>(offsets(i + 1) - offsets(i)),
        static_cast<long long>(inliers(i)), p_pi(i, 0), p_pi(i, 1), p_pi(i, 2), extent(i, 0),
        extent(i, 1), extent(i, 2), w(i, 0), w(i, 1), w(i, 2));
  }
  return m == 1 && valid(0) ? 0 : 1;
}
