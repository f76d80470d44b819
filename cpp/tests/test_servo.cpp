// camproj::servo without Python: the interaction matrix of a point and the SIPVS control
// law (seed §2.3, §4) driving four image points to their goal in a simulated camera.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "camproj/servo.hpp"

namespace servo = camproj::servo;

namespace {

/// Normalised image points of camera-frame points P (4 x 3).
servo::Points4 project(const Eigen::Matrix<double, 4, 3>& P) {
  servo::Points4 s;
  for (int i = 0; i < 4; ++i) s.row(i) << P(i, 0) / P(i, 2), P(i, 1) / P(i, 2);
  return s;
}

/// The points seen after the camera moves with twist v (camera frame) for dt seconds.
Eigen::Matrix<double, 4, 3> move(const Eigen::Matrix<double, 4, 3>& P, const servo::Vector6d& v,
                                 double dt) {
  Eigen::Matrix<double, 4, 3> Q;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p = P.row(i).transpose();
    const Eigen::Vector3d pd = -v.head<3>() - v.tail<3>().cross(p);
    Q.row(i) = (p + dt * pd).transpose();
  }
  return Q;
}

}  // namespace

TEST(Servo, PointInteractionIsTheClassicMatrix) {
  const double x = 0.1, y = -0.2, Z = 0.8;
  Eigen::Matrix<double, 2, 6> want;
  want << -1 / Z, 0, x / Z, x * y, -(1 + x * x), y, 0, -1 / Z, y / Z, 1 + y * y, -x * y, -x;
  EXPECT_TRUE(servo::point_interaction(x, y, Z).isApprox(want, 1e-15));
}

TEST(Servo, SipvsImageOnlyConvergesOnTheGoal) {
  // goal: a 10 cm square 0.5 m ahead; start: shifted, rotated about z and farther
  Eigen::Matrix<double, 4, 3> G;
  G << -0.05, -0.05, 0.5, 0.05, -0.05, 0.5, 0.05, 0.05, 0.5, -0.05, 0.05, 0.5;
  const double a = 0.3;
  Eigen::Matrix<double, 4, 3> P;
  for (int i = 0; i < 4; ++i) {
    P.row(i) << std::cos(a) * G(i, 0) - std::sin(a) * G(i, 1) + 0.03,
        std::sin(a) * G(i, 0) + std::cos(a) * G(i, 1) - 0.02, G(i, 2) + 0.15;
  }
  const servo::Points4 goal = project(G);
  servo::SipvsGains g;
  g.alpha_pose = 0.0;  // image rows only: no pose estimate needed
  const double dt = 0.1;
  servo::Vector6d v_prev = servo::Vector6d::Zero();
  servo::Points4 s_prev = project(P);
  const double e0 = (project(P) - goal).norm();
  double e_prev = e0;
  for (int k = 0; k < 200; ++k) {
    const servo::Points4 s = project(P);
    const Eigen::Vector4d Z = P.col(2);
    const servo::Points4 ds = (s - s_prev) / dt;  // the measured image velocity
    const servo::SipvsStep step =
        servo::sipvs_step(s, goal, servo::Vector6d::Zero(), Z, v_prev, ds, g);
    ASSERT_TRUE(step.twist.allFinite());
    P = move(P, step.twist, dt);
    v_prev = step.twist;
    s_prev = s;
    const double e = (project(P) - goal).norm();
    if (k < 20) {
      EXPECT_LT(e, e_prev) << "step " << k;  // the error falls from the start
    }
    e_prev = e;
  }
  EXPECT_LT(e_prev, 1e-3 * e0);
}

TEST(Servo, BadGainsThrow) {
  servo::SipvsGains g;
  g.gain = -1.0;
  EXPECT_THROW(servo::check_gains(g), std::invalid_argument);
  g = servo::SipvsGains{};
  g.alpha_image = g.alpha_pose = 0.0;
  EXPECT_THROW(servo::check_gains(g), std::invalid_argument);
}
