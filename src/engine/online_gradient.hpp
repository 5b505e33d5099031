#pragma once
/// @file online_gradient.hpp
/// Exact derivatives of the moving-axis evaluation (online redundancy), for gradient-based
/// trajectory optimisation.
///
/// At one sample the torques tau, the linear-motor forces F, the crank rates and the margins
/// depend on the axes' states (s_i, sdot_i, sddot_i) of that sample only; along a path those
/// are linear in the control values through the B-spline basis (core/axis_path.hpp), so the
/// Jacobian with respect to the control values is banded. sample_sensitivity gives the
/// per-sample partials by forward-mode dual numbers through the same virtual-work model as
/// evaluate_pose (core/dynamics.hxx): each leg's terms with three directions (its own axis
/// state), then the cofactor solve J_p^T y = F with nine. The value parts equal evaluate_pose's
/// to rounding (tested); the partials are checked against central finite differences.

#include <Eigen/Core>

#include "core/model.hpp"
#include "core/types.hpp"
#include "core/kinematics.hpp"

namespace pkmx {

/// One sample's values and partials. Directions: q = (s_0, sdot_0, sddot_0, s_1, ..., sddot_2),
/// column 3 i + d for axis i and derivative order d.
struct SampleSensitivity {
  Vec3 tau = Vec3::Zero();        ///< N m
  Vec3 force = Vec3::Zero();      ///< N, linear motors
  Vec3 theta_dot = Vec3::Zero();  ///< rad/s, crank rates
  Vec3 sin_gap = Vec3::Zero();    ///< sin(alpha_i - theta_i) (signed; |.| is the Type I margin)
  double type2 = 0.0;             ///< det N / prod |N_i| (signed; |.| is the Type II margin below 1)
  double det_Jp = 0.0;
  Eigen::Matrix<double, 3, 9> dtau = Eigen::Matrix<double, 3, 9>::Zero();
  Eigen::Matrix<double, 3, 9> dforce = Eigen::Matrix<double, 3, 9>::Zero();
  /// Row i: leg i's crank rate / sin_gap with respect to its own axis state (s_i, sdot_i, sddot_i).
  Eigen::Matrix3d dtheta_dot = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d dsin_gap = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 1, 9> dtype2 = Eigen::Matrix<double, 1, 9>::Zero();
};

/// Values and partials at one sample: the design's leg offsets are the axis positions s_i,
/// `axes` their rates. False when the pose is unreachable or exactly singular (no partials).
/// `moving` (bit i: axis i) names the axes whose partials are wanted: the others' columns are
/// zero and their legs are evaluated without dual numbers. Allocation-free.
bool sample_sensitivity(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot, WorkingMode mode,
                        const AxisMotion& axes, SampleSensitivity& out, unsigned moving = 7U);

}  // namespace pkmx
