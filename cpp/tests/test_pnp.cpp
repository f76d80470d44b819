// camproj::pnp without Python: the camera pose from four coplanar points (the servo's
// dots, seed Sec. 4) refined from a guess a few degrees and centimetres off.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

#include "camproj/pnp.hpp"

namespace pnp = camproj::pnp;

namespace {

using Rows3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Rows2 = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

// The pixels of X under (R, t), K and dist, by pnp.hpp's model.
Rows2 project(const Rows3& X, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
              const Eigen::Matrix3d& K, const double d[5]) {
  Rows2 px(X.rows(), 2);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Vector3d Y = R * X.row(i).transpose() + t;
    const double x = Y[0] / Y[2], y = Y[1] / Y[2], r2 = x * x + y * y;
    const double rho = 1 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
    const double xd = x * rho + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x);
    const double yd = y * rho + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y;
    px.row(i) << K(0, 0) * xd + K(0, 2), K(1, 1) * yd + K(1, 2);
  }
  return px;
}

}  // namespace

TEST(Pnp, RecoversThePoseOfExactPixelsFromAGuessOff) {
  Rows3 X(4, 3);
  X << -0.03, -0.03, 0, 0.03, -0.03, 0, 0.03, 0.03, 0, -0.03, 0.03, 0;
  Eigen::Matrix3d K;
  K << 458, 0, 319.1, 0, 457.7, 239.6, 0, 0, 1;
  const double dist[5] = {0.066, 0.023, 0.001, -0.002, 0.004};
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.3, -0.8, 0.2).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(0.02, -0.01, 0.4);
  const Rows2 px = project(X, R, t, K, dist);
  const Eigen::Matrix3d R0 =
      Eigen::AngleAxisd(0.05, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix() * R;
  const pnp::PoseFit fit =
      pnp::refine_pose(X, px, K, dist, R0, t + Eigen::Vector3d(0.01, 0, -0.02));
  ASSERT_TRUE(fit.ok);
  EXPECT_LT((fit.R - R).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((fit.t - t).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT(fit.rms_px, 1e-8);
  EXPECT_NEAR((fit.R.transpose() * fit.R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
}

TEST(Pnp, BadInputThrows) {
  Rows3 X = Rows3::Zero(4, 3);
  const Rows2 px = Rows2::Constant(4, 2, 300.0);
  Eigen::Matrix3d K;
  K << 458, 0, 319.1, 0, 457.7, 239.6, 0, 0, 1;
  const double dist[5] = {0, 0, 0, 0, 0};
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d t(0, 0, 0.5);
  EXPECT_THROW(pnp::refine_pose(X.topRows(2), px.topRows(2), K, dist, I, t), std::invalid_argument);
  EXPECT_THROW(pnp::refine_pose(X, px, 2 * I, dist, I, t), std::invalid_argument);
  const double bad[5] = {NAN, 0, 0, 0, 0};
  EXPECT_THROW(pnp::refine_pose(X, px, K, bad, I, t), std::invalid_argument);
  EXPECT_THROW(pnp::refine_pose(X, px, K, dist, I, t, 0), std::invalid_argument);
  // every point behind the camera: no pose, no exception
  EXPECT_FALSE(pnp::refine_pose(X, px, K, dist, I, -t).ok);
}

TEST(Pnp, OneEstimatorStepFromAnEmptyMeanIsThePnpReading) {
  // from empty sums, the estimate of the arm's frame is this frame's reading A = T_w_c
  // inv(T_a_c), and the pose returned is A T_a_c = the PnP pose
  Rows3 X(4, 3);
  X << 0.1, -0.03, 0.9, 0.16, -0.03, 0.9, 0.16, 0.03, 0.9, 0.1, 0.03, 0.9;
  Eigen::Matrix3d K;
  K << 458, 0, 319.1, 0, 457.7, 239.6, 0, 0, 1;
  const double dist[5] = {0.066, 0.023, 0.001, -0.002, 0.004};
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(-0.1, 0.02, -0.45);  // T_c_w
  Eigen::Matrix4d T_a_c = Eigen::Matrix4d::Identity();
  T_a_c.topLeftCorner<3, 3>() = Eigen::AngleAxisd(1.0, Eigen::Vector3d(1, 0, 0)).toRotationMatrix();
  T_a_c.topRightCorner<3, 1>() << 0.3, -0.2, 0.5;
  const Rows2 px = project(X, R, t, K, dist);
  const pnp::PoseStep step = pnp::pose_step(X, px, K, dist, R, t, true, T_a_c, {}, 0.95);
  ASSERT_TRUE(step.ok);
  Eigen::Matrix4d T_w_c = Eigen::Matrix4d::Identity();
  T_w_c.topLeftCorner<3, 3>() = R.transpose();
  T_w_c.topRightCorner<3, 1>() = -R.transpose() * t;
  EXPECT_LT((step.T_w_c_pnp - T_w_c).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((step.T_w_c - T_w_c).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((step.T_w_a - T_w_c * T_a_c.inverse()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_GT(step.mean.W, 0.0);
  EXPECT_THROW(pnp::pose_step(X, px, K, dist, R, t, true, T_a_c, {}, 1.5), std::invalid_argument);
}
