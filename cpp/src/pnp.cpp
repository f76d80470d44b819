// Levenberg-Marquardt refinement of a camera pose from points (camproj/pnp.hpp).
#include "camproj/pnp.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace camproj::pnp {

namespace {

using Rows3 = Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>;
using Rows2 = Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

struct Camera {
  double fx, fy, cx, cy, k1, k2, p1, p2, k3;
};

/// The residual π(Y) - p of one point and, when J is given, its 2 x 6 Jacobian with
/// respect to (δω, δt) at the current pose (RX = R X, Y = RX + t). False behind the camera.
bool residual(const Camera& c, const Eigen::Vector3d& RX, const Eigen::Vector3d& Y, double pu,
              double pv, Eigen::Vector2d& r, Eigen::Matrix<double, 2, 6>* J) {
  if (!(Y[2] > 0)) return false;
  const double iz = 1.0 / Y[2], x = Y[0] * iz, y = Y[1] * iz;
  const double r2 = x * x + y * y;
  const double rho = 1 + r2 * (c.k1 + r2 * (c.k2 + r2 * c.k3));
  const double xd = x * rho + 2 * c.p1 * x * y + c.p2 * (r2 + 2 * x * x);
  const double yd = y * rho + c.p1 * (r2 + 2 * y * y) + 2 * c.p2 * x * y;
  r << c.fx * xd + c.cx - pu, c.fy * yd + c.cy - pv;
  if (J == nullptr) return true;
  const double D = c.k1 + r2 * (2 * c.k2 + 3 * c.k3 * r2);  // dρ/d(r²)
  Eigen::Matrix2d Jd;                                       // ∂(x', y')/∂(x, y)
  Jd << rho + 2 * x * x * D + 2 * c.p1 * y + 6 * c.p2 * x,
      2 * x * y * D + 2 * c.p1 * x + 2 * c.p2 * y, 2 * x * y * D + 2 * c.p1 * x + 2 * c.p2 * y,
      rho + 2 * y * y * D + 6 * c.p1 * y + 2 * c.p2 * x;
  Eigen::Matrix<double, 2, 3> Jp;  // ∂(u, v)/∂Y
  Jp << iz, 0, -x * iz, 0, iz, -y * iz;
  Jp = (Eigen::Vector2d(c.fx, c.fy).asDiagonal() * Jd) * Jp;
  Eigen::Matrix3d skew;  // ∂Y/∂δω = -[RX]×
  skew << 0, RX[2], -RX[1], -RX[2], 0, RX[0], RX[1], -RX[0], 0;
  J->leftCols<3>() = Jp * skew;
  J->rightCols<3>() = Jp;
  return true;
}

/// E at (R, t), or +inf where a point is behind the camera.
double cost(const Camera& c, const Rows3& X, const Rows2& px, const Eigen::Matrix3d& R,
            const Eigen::Vector3d& t) {
  double e = 0;
  Eigen::Vector2d r;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Vector3d RX = R * X.row(i).transpose();
    if (!residual(c, RX, RX + t, px(i, 0), px(i, 1), r, nullptr)) {
      return std::numeric_limits<double>::infinity();
    }
    e += r.squaredNorm();
  }
  return e;
}

}  // namespace

PoseFit refine_pose(const Rows3& X, const Rows2& px, const Eigen::Matrix3d& K, const double dist[5],
                    const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0, int max_iterations,
                    double step_tol) {
  const Eigen::Index n = X.rows();
  if (n < 3 || px.rows() != n) throw std::invalid_argument("px: needs n >= 3 points, as points");
  if (!K.allFinite() || K(0, 1) != 0 || K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 ||
      K(2, 2) != 1 || !(K(0, 0) > 0 && K(1, 1) > 0)) {
    throw std::invalid_argument("K: must be a pinhole matrix [[fx,0,cx],[0,fy,cy],[0,0,1]]");
  }
  for (int k = 0; k < 5; ++k) {
    if (!std::isfinite(dist[k])) throw std::invalid_argument("dist: must be finite");
  }
  if (!X.allFinite()) throw std::invalid_argument("points: must be finite");
  if (!px.allFinite()) throw std::invalid_argument("px: must be finite");
  if (!R0.allFinite()) throw std::invalid_argument("R0: must be finite");
  if (!t0.allFinite()) throw std::invalid_argument("t0: must be finite");
  if (max_iterations < 1 || max_iterations > 1000) {
    throw std::invalid_argument("max_iterations: must be in [1, 1000]");
  }
  if (!(step_tol >= 0)) throw std::invalid_argument("step_tol: must be >= 0");
  const Camera c{K(0, 0), K(1, 1), K(0, 2), K(1, 2), dist[0], dist[1], dist[2], dist[3], dist[4]};
  PoseFit fit;
  Eigen::Matrix3d R = R0;
  Eigen::Vector3d t = t0;
  double e = cost(c, X, px, R, t);
  double lambda = 1e-3;
  Mat6 H;
  Vec6 g;
  bool fresh = false;  // H and g are those of (R, t)
  for (int it = 0; it < max_iterations && std::isfinite(e); ++it) {
    fit.iterations = it + 1;
    if (!fresh) {
      H.setZero();
      g.setZero();
      Eigen::Vector2d r;
      Eigen::Matrix<double, 2, 6> J;
      for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Vector3d RX = R * X.row(i).transpose();
        residual(c, RX, RX + t, px(i, 0), px(i, 1), r, &J);
        H.noalias() += J.transpose() * J;
        g.noalias() += J.transpose() * r;
      }
      fresh = true;
    }
    Mat6 A = H;
    A.diagonal() *= 1 + lambda;
    const Vec6 delta = -A.ldlt().solve(g);
    if (!delta.allFinite()) break;
    const Eigen::Vector3d w = delta.head<3>();
    const double angle = w.norm();
    const Eigen::Matrix3d dR = angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix()
                                         : Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d R1 = dR * R;
    // t moves with the rotation about the camera's origin: Y' = dR (R X) + t + δt
    const Eigen::Vector3d t1 = t + delta.tail<3>();
    const double e1 = cost(c, X, px, R1, t1);
    if (e1 < e) {
      R = R1;
      t = t1;
      e = e1;
      lambda = std::max(lambda / 10, 1e-12);
      fresh = false;
      if (angle + delta.tail<3>().norm() < step_tol) break;
    } else {
      lambda *= 10;
      if (lambda > 1e10) break;
    }
  }
  fit.R = R;
  fit.t = t;
  fit.ok = std::isfinite(e) && R.allFinite() && t.allFinite();
  fit.rms_px = std::sqrt(e / static_cast<double>(n));
  return fit;
}

PoseStep pose_step(const Rows3& X, const Rows2& px, const Eigen::Matrix3d& K, const double dist[5],
                   const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0, bool refine,
                   const Eigen::Matrix4d& T_a_c, const ArmMean& mean, double forget) {
  if (!T_a_c.allFinite()) throw std::invalid_argument("T_a_c: must be finite");
  if (!(forget >= 0 && forget <= 1)) throw std::invalid_argument("forget: must be in [0, 1]");
  if (!(mean.W >= 0 && std::isfinite(mean.W))) {
    throw std::invalid_argument("W: must be >= 0 and finite");
  }
  if (!mean.R.allFinite()) throw std::invalid_argument("R_sum: must be finite");
  if (!mean.t.allFinite()) throw std::invalid_argument("t_sum: must be finite");
  PoseStep step;
  step.mean = mean;
  Eigen::Matrix3d R_cw = R0;
  Eigen::Vector3d t_cw = t0;
  if (refine) {
    const PoseFit fit = refine_pose(X, px, K, dist, R0, t0);
    if (!fit.ok) return step;
    R_cw = fit.R;
    t_cw = fit.t;
  } else if (!R0.allFinite()) {
    throw std::invalid_argument("R0: must be finite");
  } else if (!t0.allFinite()) {
    throw std::invalid_argument("t0: must be finite");
  }
  step.ok = true;
  step.T_w_c_pnp.topLeftCorner<3, 3>() = R_cw.transpose();
  step.T_w_c_pnp.topRightCorner<3, 1>() = -(R_cw.transpose() * t_cw);
  Eigen::Matrix4d T_c_a = Eigen::Matrix4d::Identity();
  T_c_a.topLeftCorner<3, 3>() = T_a_c.topLeftCorner<3, 3>().transpose();
  T_c_a.topRightCorner<3, 1>() =
      -(T_a_c.topLeftCorner<3, 3>().transpose() * T_a_c.topRightCorner<3, 1>());
  const Eigen::Matrix4d A = step.T_w_c_pnp * T_c_a;
  const Eigen::Vector2d centre = px.colwise().mean().transpose();
  double size = 0;
  for (Eigen::Index i = 0; i < px.rows(); ++i) size += (px.row(i).transpose() - centre).norm();
  size /= static_cast<double>(px.rows());
  const double w = std::pow(size / 100.0, 4);
  step.mean.W = forget * mean.W + w;
  step.mean.R = forget * mean.R + w * A.topLeftCorner<3, 3>();
  step.mean.t = forget * mean.t + w * A.topRightCorner<3, 1>();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(step.mean.R,
                                              Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  U.col(2) *= (U * svd.matrixV().transpose()).determinant();
  step.T_w_a.topLeftCorner<3, 3>() = U * svd.matrixV().transpose();
  step.T_w_a.topRightCorner<3, 1>() = step.mean.t / step.mean.W;
  step.T_w_c = step.T_w_a * T_a_c;
  return step;
}

}  // namespace camproj::pnp
