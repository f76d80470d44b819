// Control laws of the grasping stage (seed §2.3 and §4): one call per control step, the
// camera-frame velocity twist (v, ω) out, in the camera frame (OpenCV axes), m/s and rad/s.
// The design and its convergence argument are in docs/sipvs.md.
//
// Conventions: 4 image points in normalised coordinates (x, y) = (X/Z, Y/Z) of the
// current camera c, their goal coordinates (x*, y*) at the goal camera c*; the pose error
// p = (t, θu) is the pose of c in c* (T_cstar_c of docs/frames.md): t = c*t_c and θu the
// angle-axis of c*R_c. Every twist is v = (v_x, v_y, v_z, ω_x, ω_y, ω_z).
//
// 1. sipvs_step (Simultaneous Image and Position VS, the seed's ref. 26):
//    a) depth adaptation on the inverse depths ρ̂_i = 1/Ẑ_i, from the previous twist
//       v_prev = (v, ω) and the measured image velocity ṡ_i of each point:
//         L_i(ρ) = [ρ A_i  B_i], A_i = [[-1, 0, x], [0, -1, y]],
//         B_i = [[xy, -(1+x²), y], [1+y², -xy, -x]]   (Chaumette–Hutchinson 2006, Eq. 11)
//         a_i = A_i v, ε_i = ṡ_i - ρ̂_i a_i - B_i ω     (prediction error of the motion)
//         ρ̂_i += γ a_iᵀ ε_i / (ε₀ + a_iᵀ a_i)          (normalised gradient step)
//         ρ̂_i clamped to [1/Z_max, 1/Z_min], Ẑ_i = 1/ρ̂_i.
//    b) e = [α_s (s - s*); α_p p] (14), L̂ = [α_s L_s(s, Ẑ); α_p L_p(p)] (14x6) with
//       L_p = [[c*R_c, 0], [0, L_θu]], L_θu = I + θ/2 [u]x + (1 - sinc θ / sinc²(θ/2)) [u]x²,
//       v = -λ L̂⁺ e. With α_p > 0, L̂ has full column rank (σ_min(L_p) = 1), so
//       L̂⁺ = (L̂ᵀL̂)⁻¹L̂ᵀ (Cholesky of the 6x6 normal matrix); with α_p = 0 the SVD
//       pseudo-inverse with singular values below 1e-6 σ_max dropped.
// 2. IbvsVisp: vpServo EYEINHAND_CAMERA, interaction CURRENT, PSEUDO_INVERSE, constant
//    λ, 4 vpFeaturePoint (x, y, Z) against (x*, y*): v = -λ L_s(s, Z)⁺ (s - s*).
// 3. PbvsVisp: vpServo EYEINHAND_CAMERA, CURRENT, PSEUDO_INVERSE, constant λ, on
//    vpFeatureTranslation(cdMc) and vpFeatureThetaU(cdRc) built from c*M_c = (t, θu), with
//    s* = 0: v = -λ L_p⁺ p, i.e. v = -λ c*R_cᵀ t, ω = -λ θu.
// The numpy twins are camproj.reference.servo.
#pragma once

#include <Eigen/Core>
#include <memory>

namespace camproj::servo {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Points4 = Eigen::Matrix<double, 4, 2, Eigen::RowMajor>;

struct SipvsGains {
  double gain = 0.5;         ///< λ, 1/s
  double alpha_image = 1.0;  ///< α_s, weight of the 8 image rows
  double alpha_pose = 1.0;   ///< α_p, weight of the 6 pose rows
  double depth_gain = 0.3;   ///< γ of the depth adaptation, in [0, 2)
  double depth_reg = 1e-4;   ///< ε₀ of the normalised gradient, (m/s)²
  double z_min = 0.05;       ///< depth bounds of the projection, m
  double z_max = 5.0;
};

/// Throws std::invalid_argument unless λ > 0, α_s, α_p >= 0 and not both 0, 0 <= γ < 2,
/// ε₀ > 0, 0 < z_min < z_max (all finite).
void check_gains(const SipvsGains& g);

/// The 2x6 interaction matrix of a normalised image point at depth Z.
Eigen::Matrix<double, 2, 6> point_interaction(double x, double y, double Z);

/// The 6x6 PBVS interaction matrix of p = (c*t_c, θu): [[c*R_c, 0], [0, L_θu]].
Eigen::Matrix<double, 6, 6> pose_interaction(const Vector6d& pose_error);

struct SipvsStep {
  Vector6d twist;
  Eigen::Vector4d depths;
};

/// One SIPVS step (header comment, 1). Inputs must be finite and depths > 0; throws
/// std::invalid_argument otherwise.
SipvsStep sipvs_step(const Points4& points, const Points4& goal_points, const Vector6d& pose_error,
                     const Eigen::Vector4d& depths, const Vector6d& v_prev,
                     const Points4& points_velocity, const SipvsGains& gains);

/// IBVS on the 4 points through a vpServo kept between calls (header comment, 2).
class IbvsVisp {
 public:
  explicit IbvsVisp(double gain);
  ~IbvsVisp();
  IbvsVisp(const IbvsVisp&) = delete;
  IbvsVisp& operator=(const IbvsVisp&) = delete;
  Vector6d step(const Points4& points, const Points4& goal_points, const Eigen::Vector4d& depths);
  double gain() const { return gain_; }

 private:
  struct Impl;
  double gain_;
  std::unique_ptr<Impl> impl_;
};

/// PBVS on (c*t_c, θu) through a vpServo kept between calls (header comment, 3).
class PbvsVisp {
 public:
  explicit PbvsVisp(double gain);
  ~PbvsVisp();
  PbvsVisp(const PbvsVisp&) = delete;
  PbvsVisp& operator=(const PbvsVisp&) = delete;
  Vector6d step(const Vector6d& pose_error);
  double gain() const { return gain_; }

 private:
  struct Impl;
  double gain_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace camproj::servo
