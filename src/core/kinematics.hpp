#pragma once
/// @file kinematics.hpp
/// Inverse and forward kinematics, Jacobians (paper Eq. 35), velocity and acceleration IK and
/// singularity margins of the planar 3RRR with (possibly moved) base joints.
///
/// Conventions (all angles absolute, from the x axis, rad):
///   theta_i  crank angle:  M_i = A_i + l1_i u(theta_i)
///   alpha_i  coupler angle: B_i = M_i + l2_i u(alpha_i)
///   mode sign of leg i = sign of z((M_i - A_i) x (B_i - M_i)) = sign of sin(alpha_i - theta_i)

#include <array>
#include <optional>
#include <string>

#include "core/model.hpp"
#include "core/types.hpp"

namespace pkmx {

/// One leg solved for a given platform-joint position.
struct LegSolution {
  bool reachable = false;
  /// How far |A_i B_i| lies outside [|l1 - l2|, l1 + l2], m (0 when reachable; > 0 when not).
  double violation = 0.0;
  bool too_far = false;  ///< unreachable because |A_i B_i| > l1 + l2 (else < |l1 - l2|)
  Vec2 base_A = Vec2::Zero();
  Vec2 elbow_M = Vec2::Zero();
  Vec2 platform_B = Vec2::Zero();
  Vec2 u_theta = Vec2::UnitX();  ///< u(theta_i): the crank direction
  Vec2 u_alpha = Vec2::UnitX();  ///< u(alpha_i): the coupler direction
  /// theta_i in (-pi, pi]. Computed on demand: the evaluation itself needs only u_theta.
  double theta() const { return std::atan2(u_theta.y(), u_theta.x()); }
  /// alpha_i in (-pi, pi].
  double alpha() const { return std::atan2(u_alpha.y(), u_alpha.x()); }
  /// sin(alpha_i - theta_i): 0 when the leg is straight or folded (Type I), sign = mode sign.
  double sin_gap = 0.0;
};

/// Solves one leg: base A, target platform joint B, mode sign (+1 or -1). Never NaN: an
/// unreachable target gives reachable = false with its violation and the nearest crank angle.
inline LegSolution solve_leg(const Leg& leg, const Vec2& base_A, const Vec2& platform_B, int sign);
/// solve_leg's reach test: a platform joint at distance dist from the base (NaN: out of reach).
inline bool leg_in_reach(const Leg& leg, double dist);
/// inverse_kinematics(design, p, mode, cos_phi, sin_phi).reachable (in any mode) without solving
/// the legs: the same test on the same distances.
inline bool in_reach(const Design& design, const Pose& p, double cos_phi, double sin_phi);

/// Inverse kinematics of the whole machine at pose p for one working mode.
struct IkResult {
  bool reachable = false;
  int failed_leg = -1;           ///< first unreachable leg (0-based), -1 if all reach
  double violation = 0.0;        ///< of failed_leg, m
  WorkingMode mode;
  std::array<LegSolution, 3> legs{};

  /// "" when reachable, else e.g. "leg 2 out of reach by 0.0123 m (|A2B2| = 2.0123 m > l1 + l2 = 2 m)".
  std::string reason() const;
  Vec3 theta() const { return {legs[0].theta(), legs[1].theta(), legs[2].theta()}; }
  Vec3 alpha() const { return {legs[0].alpha(), legs[1].alpha(), legs[2].alpha()}; }
};

IkResult inverse_kinematics(const Design& design, const Pose& p, WorkingMode mode);
/// The same with cos(p.z()) and sin(p.z()) given (computed once by a caller that solves many
/// poses at one orientation, e.g. a grid): the same result, bit for bit, as the call above when
/// cos_phi = std::cos(p.z()) and sin_phi = std::sin(p.z()).
inline IkResult inverse_kinematics(const Design& design, const Pose& p, WorkingMode mode, double cos_phi, double sin_phi);
/// All 8 working modes at once, in code order (WorkingMode{k} at index k).
std::array<IkResult, 8> inverse_kinematics_all(const Design& design, const Pose& p);

/// Platform joint B_i = C + R(phi) cb_i (the one formula every route uses, so they agree bitwise).
inline Vec2 platform_joint_world(const Leg& leg, const Pose& p, double cos_phi, double sin_phi) {
  const Vec2& cb = leg.platform_joint;
  return {p.x() + (cos_phi * cb.x() - sin_phi * cb.y()), p.y() + (sin_phi * cb.x() + cos_phi * cb.y())};
}
inline Vec2 platform_joint_world(const Leg& leg, const Pose& p) {
  return platform_joint_world(leg, p, std::cos(p.z()), std::sin(p.z()));
}

/// The platform arm R(phi) cb_i of a solved leg (B_i - C), m.
inline Vec2 platform_arm(const LegSolution& s, const Pose& p) { return s.platform_B - Vec2(p.x(), p.y()); }

/// Jacobians of Eq. (35): J_p pdot = J_theta thetadot, and singularity measures.
struct Jacobians {
  Mat3 J_p = Mat3::Zero();       ///< row i = [n_i^T, n_i^T E R(phi) cb_i], n_i = B_i - M_i (m, m^2)
  Vec3 J_theta = Vec3::Zero();   ///< diagonal: l1_i n_i^T E u(theta_i) = l1 l2 sin(alpha - theta) (m^2)
  double det_Jp = 0.0;           ///< m^4
  /// Type I margin in [0, 1]: min_i |sin(alpha_i - theta_i)| = min_i |J_theta_ii| / (l1_i l2_i).
  /// 0 when a leg is straight or folded, 1 when every crank is perpendicular to its coupler.
  double type1_margin = 0.0;
  /// Type II margin in [0, 1]: |det N| / prod_i |N_i|, N_i = [u(alpha_i)^T, u(alpha_i)^T E R cb_i / L]
  /// (rows of J_p made unit-free: divided by l2_i, phi column divided by the characteristic
  /// length L). By Hadamard's inequality it lies in [0, 1]; 0 exactly at Type II singularities,
  /// 1 when the three normalised constraint wrenches are mutually orthogonal.
  double type2_margin = 0.0;
  /// Inverse condition number of N (SVD), in [0, 1]; a second, more expensive Type II measure
  /// reported by `pkmx inspect`, not used in batch runs.
  double type2_inverse_condition = 0.0;

  /// J = J_theta^-1 J_p (thetadot = J pdot). Only meaningful when type1_margin > 0.
  Mat3 J() const { return J_theta.cwiseInverse().asDiagonal() * J_p; }
};

/// Jacobians and margins at a reachable IK solution.
inline Jacobians jacobians(const Design& design, const Pose& p, const IkResult& ik, bool with_svd = false);

/// Joint rates from platform velocity and acceleration (velocity and acceleration IK).
struct JointRates {
  Vec3 theta_dot = Vec3::Zero();
  Vec3 alpha_dot = Vec3::Zero();
  Vec3 theta_ddot = Vec3::Zero();
  Vec3 alpha_ddot = Vec3::Zero();
};

/// Per-leg rates from the velocity and acceleration of its platform joint B (base at rest).
/// Requires sin_gap != 0 (not Type I).
struct LegRates {
  double theta_dot, alpha_dot, theta_ddot, alpha_ddot;
};
inline LegRates leg_rates(const Leg& leg, const LegSolution& s, const Vec2& v_B, const Vec2& a_B);

/// Motion of the linear axes along their rails (online redundancy): the axis positions s_i are
/// the legs' offsets (Leg::offset), these are their rates. Zero: the axes are at rest (offline).
struct AxisMotion {
  Vec3 s_dot = Vec3::Zero();   ///< m/s along +u_i
  Vec3 s_ddot = Vec3::Zero();  ///< m/s^2 along +u_i
};

/// Per-leg rates with a moving base: v_A = sdot u, a_A = sddot u. Differentiating
/// A + l1 u(theta) + l2 u(alpha) = B shows that only B - A matters: the rates are those of a
/// fixed base with (v_B - v_A, a_B - a_A). With v_A = a_A = 0 it is leg_rates bit for bit.
inline LegRates leg_rates(const Leg& leg, const LegSolution& s, const Vec2& v_B, const Vec2& a_B, const Vec2& v_A,
                          const Vec2& a_A) {
  return leg_rates(leg, s, Vec2(v_B - v_A), Vec2(a_B - a_A));
}

/// Velocity and acceleration of platform joint B_i from (pdot, pddot); arm r = R(phi) cb_i.
inline void platform_joint_motion(const Vec2& r, const Vec3& pdot, const Vec3& pddot, Vec2& v_B, Vec2& a_B) {
  v_B = Vec2(pdot.x(), pdot.y()) + pdot.z() * perp(r);
  a_B = Vec2(pddot.x(), pddot.y()) + pddot.z() * perp(r) - pdot.z() * pdot.z() * r;
}

/// Requires a reachable IK with no leg exactly at a Type I singularity.
JointRates joint_rates(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                       const IkResult& ik);
/// Same with the linear axes moving (positions: the legs' offsets; rates: axes).
JointRates joint_rates(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                       const IkResult& ik, const AxisMotion& axes);

/// dtheta_i/ds_i at fixed platform pose: -u(alpha_i) . u_i / (l1_i sin(alpha_i - theta_i)).
inline double crank_rate_per_axis(const Leg& leg, const LegSolution& s) {
  return -s.u_alpha.dot(leg.rail) / (leg.crank_length * s.sin_gap);
}

/// Forward kinematics: the pose with crank angles theta, by Newton's method on the loop equations
/// |B_i(p) - M_i(theta_i)|^2 = l2_i^2 from a nearby pose (the assembly mode of the guess is kept).
/// Returns nullopt when Newton does not converge (|residual| < tol) in max_iter steps.
std::optional<Pose> forward_kinematics(const Design& design, const Vec3& theta, const Pose& guess,
                                       double tol = 1e-13, int max_iter = 50);

}  // namespace pkmx

#include "core/kinematics.hxx"
