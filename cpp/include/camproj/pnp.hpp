// The wrist camera's pose from the servo's tracked points (seed Sec. 4: PBVS and SIPVS need
// the camera pose; camproj.servo.pose.PoseEstimator takes it from the four projected dots,
// whose table positions are known, starting from the odometry's prior).
//
// refine_pose: the pose (R, t) that maps the points X_i (object frame) to the camera
// frame, Y_i = R X_i + t, minimising the sum of squared reprojection errors
//   E = Σ_i |π(Y_i) - p_i|²,
// π the pinhole with OpenCV's five-coefficient distortion (k1, k2, p1, p2, k3):
//   x = Y0 / Y2, y = Y1 / Y2, r² = x² + y², ρ = 1 + k1 r² + k2 r⁴ + k3 r⁶,
//   x' = x ρ + 2 p1 x y + p2 (r² + 2 x²), y' = y ρ + p1 (r² + 2 y²) + 2 p2 x y,
//   π = (fx x' + cx, fy y' + cy).
// This is the objective of OpenCV's solvePnP (SOLVEPNP_ITERATIVE with an extrinsic
// guess), here minimised by Levenberg-Marquardt (Levenberg 1944, Marquardt 1963; Hartley
// and Zisserman, Multiple View Geometry, 2nd ed., Sec. A6.2) from the guess (R0, t0), with
// the update Y ← exp([δω]×) (R X) + t + δt (the rotation increment on the left, so that
// ∂Y/∂δω = -[R X]×, ∂Y/∂δt = I), the damped normal equations
// (JᵀJ + λ diag(JᵀJ)) δ = -Jᵀr, λ from 1e-3, divided by 10 after a step that lowers E
// and multiplied by 10 (the step refused) after one that does not. It stops when the step
// is below `step_tol` (|δω| + |δt|), after `max_iterations` steps, or when λ exceeds
// 1e10. The minimum is OpenCV's; only where each stops differs (OpenCV: a change of the
// parameters below FLT_EPSILON relative, or 20 iterations).
#pragma once

#include <Eigen/Core>

namespace camproj::pnp {

struct PoseFit {
  bool ok = false;  // finite, every point in front of the camera
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  int iterations = 0;   // steps taken (accepted or refused)
  double rms_px = 0.0;  // sqrt(E / n)
};

/// X: n x 3 object points, px: n x 2 (distorted) pixels, n >= 3; K pinhole
/// [[fx,0,cx],[0,fy,cy],[0,0,1]]; dist: k1, k2, p1, p2, k3. Throws std::invalid_argument for
/// n < 3, a bad K, non-finite input or max_iterations outside [1, 1000].
PoseFit refine_pose(
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>& X,
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>& px,
    const Eigen::Matrix3d& K, const double dist[5], const Eigen::Matrix3d& R0,
    const Eigen::Vector3d& t0, int max_iterations = 50, double step_tol = 1e-12);

/// The weighted sums of the estimator's readings of the arm's frame in the Kinect frame
/// (camproj.servo.pose.PoseEstimator): W = Σ f^(k-i) w_i, R = Σ f^(k-i) w_i R(A_i),
/// t = Σ f^(k-i) w_i t(A_i).
struct ArmMean {
  double W = 0.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

struct PoseStep {
  bool ok = false;  // the PnP pose is finite (refine_pose's ok)
  Eigen::Matrix4d T_w_c_pnp = Eigen::Matrix4d::Identity();  // this frame's PnP pose
  Eigen::Matrix4d T_w_a = Eigen::Matrix4d::Identity();      // the estimate Â
  Eigen::Matrix4d T_w_c = Eigen::Matrix4d::Identity();      // Â T_a_c: the pose returned
  ArmMean mean;                                             // the sums after this frame
};

/// One update of the servo's pose estimator (camproj.servo.pose.PoseEstimator; seed Sec. 4's
/// pose from the tracked points, steadied by the arm's odometry): the PnP pose of this
/// frame, (R_c_w, t_c_w) = refine_pose from (R0, t0) when `refine`, else (R0, t0) as given
/// (the first frame's IPPE pose); T_w_c = its inverse; the reading A = T_w_c inv(T_a_c),
/// weighted by w = (s / 100)⁴, s the points' mean distance in pixels to their centroid;
/// the sums W ← f W + w, R ← f R + w R(A), t ← f t + w t(A); Â = (the rotation nearest R,
/// U diag(1, 1, det(U Vᵀ)) Vᵀ from R's SVD, t / W); and Â T_a_c. Where the PnP is not ok,
/// the sums are returned unchanged. Throws std::invalid_argument as refine_pose, and for
/// a non-finite T_a_c, R0, t0 or sums, forget outside [0, 1] or W < 0.
PoseStep pose_step(
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>& X,
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>& px,
    const Eigen::Matrix3d& K, const double dist[5], const Eigen::Matrix3d& R0,
    const Eigen::Vector3d& t0, bool refine, const Eigen::Matrix4d& T_a_c, const ArmMean& mean,
    double forget);

}  // namespace camproj::pnp
