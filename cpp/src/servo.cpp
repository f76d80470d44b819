// Control laws of the grasping stage: SIPVS on Eigen, IBVS and PBVS through ViSP vpServo.
// See camproj/servo.hpp and docs/sipvs.md.
#include "camproj/servo.hpp"

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpThetaUVector.h>
#include <visp3/core/vpTranslationVector.h>
#include <visp3/visual_features/vpFeaturePoint.h>
#include <visp3/visual_features/vpFeatureThetaU.h>
#include <visp3/visual_features/vpFeatureTranslation.h>
#include <visp3/vs/vpServo.h>

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace camproj::servo {

namespace {

void require_finite(const double* v, int n, const char* name) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) throw std::invalid_argument(std::string(name) + ": non-finite value");
  }
}

void require_gain(double gain) {
  if (!(std::isfinite(gain) && gain > 0.0)) {
    throw std::invalid_argument("gain: must be finite and > 0");
  }
}

void require_depths(const Eigen::Vector4d& depths) {
  require_finite(depths.data(), 4, "depths");
  if ((depths.array() <= 0.0).any()) throw std::invalid_argument("depths: must be > 0");
}

Vector6d to_vector6(const vpColVector& v) {
  Vector6d out;
  for (int i = 0; i < 6; ++i) out[i] = v[static_cast<unsigned int>(i)];
  return out;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& u) {
  Eigen::Matrix3d S;
  S << 0.0, -u.z(), u.y(), u.z(), 0.0, -u.x(), -u.y(), u.x(), 0.0;
  return S;
}

double sinc(double x) { return std::abs(x) < 1e-8 ? 1.0 : std::sin(x) / x; }

}  // namespace

void check_gains(const SipvsGains& g) {
  const double all[] = {g.gain,      g.alpha_image, g.alpha_pose, g.depth_gain,
                        g.depth_reg, g.z_min,       g.z_max};
  require_finite(all, 7, "gains");
  require_gain(g.gain);
  if (g.alpha_image < 0.0 || g.alpha_pose < 0.0 || (g.alpha_image == 0.0 && g.alpha_pose == 0.0)) {
    throw std::invalid_argument("gains: alpha_image, alpha_pose must be >= 0, not both 0");
  }
  if (g.depth_gain < 0.0 || g.depth_gain >= 2.0) {
    throw std::invalid_argument("gains: depth_gain must be in [0, 2)");
  }
  if (g.depth_reg <= 0.0) throw std::invalid_argument("gains: depth_reg must be > 0");
  if (!(g.z_min > 0.0 && g.z_min < g.z_max)) {
    throw std::invalid_argument("gains: need 0 < z_min < z_max");
  }
}

Eigen::Matrix<double, 2, 6> point_interaction(double x, double y, double Z) {
  const double r = 1.0 / Z;
  Eigen::Matrix<double, 2, 6> L;
  L << -r, 0.0, x * r, x * y, -(1.0 + x * x), y,  //
      0.0, -r, y * r, 1.0 + y * y, -x * y, -x;
  return L;
}

Eigen::Matrix<double, 6, 6> pose_interaction(const Vector6d& pose_error) {
  const Eigen::Vector3d tu = pose_error.tail<3>();
  const double theta = tu.norm();
  // ViSP's convention: u = 0 below 1e-6 rad (L_θu = I there).
  const Eigen::Vector3d u = theta > 1e-6 ? Eigen::Vector3d(tu / theta) : Eigen::Vector3d::Zero();
  const Eigen::Matrix3d U = skew(u);
  const double s2 = sinc(0.5 * theta);
  Eigen::Matrix3d Lw =
      Eigen::Matrix3d::Identity() + 0.5 * theta * U + (1.0 - sinc(theta) / (s2 * s2)) * U * U;
  // c*R_c from θu (Rodrigues), the angle below 1e-12 giving I.
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (theta > 1e-12) {
    const Eigen::Matrix3d W = skew(tu / theta);
    R += std::sin(theta) * W + (1.0 - std::cos(theta)) * W * W;
  }
  Eigen::Matrix<double, 6, 6> L = Eigen::Matrix<double, 6, 6>::Zero();
  L.topLeftCorner<3, 3>() = R;
  L.bottomRightCorner<3, 3>() = Lw;
  return L;
}

SipvsStep sipvs_step(const Points4& points, const Points4& goal_points, const Vector6d& pose_error,
                     const Eigen::Vector4d& depths, const Vector6d& v_prev,
                     const Points4& points_velocity, const SipvsGains& gains) {
  check_gains(gains);
  require_finite(points.data(), 8, "points");
  require_finite(goal_points.data(), 8, "goal_points");
  require_finite(pose_error.data(), 6, "pose_error");
  require_finite(v_prev.data(), 6, "v_prev");
  require_finite(points_velocity.data(), 8, "points_velocity");
  require_depths(depths);

  // a) depth adaptation on ρ = 1/Z.
  const double rho_lo = 1.0 / gains.z_max, rho_hi = 1.0 / gains.z_min;
  const Eigen::Vector3d vt = v_prev.head<3>(), w = v_prev.tail<3>();
  SipvsStep out;
  for (int i = 0; i < 4; ++i) {
    const double x = points(i, 0), y = points(i, 1);
    const Eigen::Vector2d a(-vt.x() + x * vt.z(), -vt.y() + y * vt.z());
    const Eigen::Vector2d b(x * y * w.x() - (1.0 + x * x) * w.y() + y * w.z(),
                            (1.0 + y * y) * w.x() - x * y * w.y() - x * w.z());
    double rho = std::clamp(1.0 / depths[i], rho_lo, rho_hi);
    const Eigen::Vector2d eps = points_velocity.row(i).transpose() - rho * a - b;
    rho += gains.depth_gain * a.dot(eps) / (gains.depth_reg + a.squaredNorm());
    out.depths[i] = 1.0 / std::clamp(rho, rho_lo, rho_hi);
  }

  // b) the stacked law.
  Eigen::Matrix<double, 14, 6> L;
  Eigen::Matrix<double, 14, 1> e;
  for (int i = 0; i < 4; ++i) {
    L.block<2, 6>(2 * i, 0) =
        gains.alpha_image * point_interaction(points(i, 0), points(i, 1), out.depths[i]);
    e.segment<2>(2 * i) = gains.alpha_image * (points.row(i) - goal_points.row(i)).transpose();
  }
  L.bottomRows<6>() = gains.alpha_pose * pose_interaction(pose_error);
  e.tail<6>() = gains.alpha_pose * pose_error;
  if (gains.alpha_pose > 0.0) {
    const Eigen::Matrix<double, 6, 6> N = L.transpose() * L;
    out.twist = -gains.gain * N.llt().solve(L.transpose() * e);
  } else {
    const Eigen::MatrixXd Ld = L;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(Ld, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::VectorXd& sv = svd.singularValues();
    Vector6d inv = Vector6d::Zero();
    for (int k = 0; k < 6; ++k) {
      if (sv[k] > 1e-6 * sv[0]) inv[k] = 1.0 / sv[k];
    }
    const Vector6d Ute = svd.matrixU().transpose() * e;
    out.twist = -gains.gain * (svd.matrixV() * inv.cwiseProduct(Ute));
  }
  return out;
}

// ---------------------------------------------------------------------------------------
struct IbvsVisp::Impl {
  vpServo task;
  vpFeaturePoint s[4];
  vpFeaturePoint sd[4];
};

IbvsVisp::IbvsVisp(double gain) : gain_(gain) {
  require_gain(gain);
  impl_ = std::make_unique<Impl>();
  impl_->task.setServo(vpServo::EYEINHAND_CAMERA);
  impl_->task.setInteractionMatrixType(vpServo::CURRENT, vpServo::PSEUDO_INVERSE);
  impl_->task.setLambda(gain);
  for (int i = 0; i < 4; ++i) {
    impl_->s[i].buildFrom(0.0, 0.0, 1.0);
    impl_->sd[i].buildFrom(0.0, 0.0, 1.0);
    impl_->task.addFeature(impl_->s[i], impl_->sd[i]);
  }
}

IbvsVisp::~IbvsVisp() = default;

Vector6d IbvsVisp::step(const Points4& points, const Points4& goal_points,
                        const Eigen::Vector4d& depths) {
  require_finite(points.data(), 8, "points");
  require_finite(goal_points.data(), 8, "goal_points");
  require_depths(depths);
  // vpFeaturePoint throws (a RuntimeError in Python) on |Z| < 1e-6: refuse it here by name
  if ((depths.array() < 1e-6).any()) throw std::invalid_argument("depths: must be >= 1e-6 m");
  for (int i = 0; i < 4; ++i) {
    impl_->s[i].buildFrom(points(i, 0), points(i, 1), depths[i]);
    // Z of s* is unused with CURRENT; the current depth keeps it valid.
    impl_->sd[i].buildFrom(goal_points(i, 0), goal_points(i, 1), depths[i]);
  }
  return to_vector6(impl_->task.computeControlLaw());
}

// ---------------------------------------------------------------------------------------
struct PbvsVisp::Impl {
  vpServo task;
  vpFeatureTranslation t{vpFeatureTranslation::cdMc};
  vpFeatureThetaU tu{vpFeatureThetaU::cdRc};
  vpFeatureTranslation td{vpFeatureTranslation::cdMc};
  vpFeatureThetaU tud{vpFeatureThetaU::cdRc};
};

PbvsVisp::PbvsVisp(double gain) : gain_(gain) {
  require_gain(gain);
  impl_ = std::make_unique<Impl>();
  impl_->task.setServo(vpServo::EYEINHAND_CAMERA);
  impl_->task.setInteractionMatrixType(vpServo::CURRENT, vpServo::PSEUDO_INVERSE);
  impl_->task.setLambda(gain);
  const vpHomogeneousMatrix I;
  impl_->t.buildFrom(I);
  impl_->tu.buildFrom(I);
  impl_->td.buildFrom(I);  // s* = 0
  impl_->tud.buildFrom(I);
  impl_->task.addFeature(impl_->t, impl_->td);
  impl_->task.addFeature(impl_->tu, impl_->tud);
}

PbvsVisp::~PbvsVisp() = default;

Vector6d PbvsVisp::step(const Vector6d& pose_error) {
  require_finite(pose_error.data(), 6, "pose_error");
  const vpHomogeneousMatrix cdMc(vpTranslationVector(pose_error[0], pose_error[1], pose_error[2]),
                                 vpThetaUVector(pose_error[3], pose_error[4], pose_error[5]));
  impl_->t.buildFrom(cdMc);
  impl_->tu.buildFrom(cdMc);
  return to_vector6(impl_->task.computeControlLaw());
}

}  // namespace camproj::servo
