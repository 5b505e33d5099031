#pragma once
/// @file kinematics.hxx
/// Inline definitions of the per-leg kinematics declared in kinematics.hpp (Pinocchio's
/// .hpp/.hxx split): every evaluation route (per pose, per-leg tables) inlines the same body,
/// so the routes agree to the last bit and the hot loops pay no call per leg.

#include <algorithm>
#include <cmath>
#include <limits>

namespace pkmx {

inline bool leg_in_reach(const Leg& leg, double dist) {
  const double l1 = leg.crank_length;
  const double l2 = leg.coupler_length;
  const double r_min = std::abs(l1 - l2);
  const double r_max = l1 + l2;
  // A tolerance of a few ulps of the leg's size keeps exactly stretched legs (dist = l1 + l2
  // computed with rounding) reachable; they are then Type I singular, which is what they are.
  const double tol = 4.0 * std::numeric_limits<double>::epsilon() * r_max;
  // Written so that a NaN distance (a NaN pose) is unreachable, not silently reachable.
  return dist <= r_max + tol && dist >= r_min - tol;
}

inline bool in_reach(const Design& design, const Pose& p, double cos_phi, double sin_phi) {
  bool reach = true;
  for (const Leg& leg : design.legs) {
    reach &= leg_in_reach(leg, (platform_joint_world(leg, p, cos_phi, sin_phi) - leg.base()).norm());
  }
  return reach;
}

inline LegSolution solve_leg(const Leg& leg, const Vec2& base_A, const Vec2& platform_B, int sign) {
  LegSolution s;
  s.base_A = base_A;
  s.platform_B = platform_B;
  const double l1 = leg.crank_length;
  const double l2 = leg.coupler_length;
  const Vec2 d = platform_B - base_A;
  const double dist = d.norm();
  const double r_min = std::abs(l1 - l2);
  const double r_max = l1 + l2;
  if (!leg_in_reach(leg, dist)) {
    const double gamma = dist > 0.0 ? std::atan2(d.y(), d.x()) : 0.0;
    s.reachable = false;
    s.too_far = dist > r_max;
    s.violation = s.too_far ? dist - r_max : r_min - dist;
    // The nearest configuration: crank and coupler pointing at B.
    s.u_theta = unit_at(gamma);
    s.u_alpha = s.u_theta;
    s.elbow_M = base_A + l1 * s.u_theta;
    s.sin_gap = 0.0;
    return s;
  }
  s.reachable = true;
  // Law of cosines in triangle A M B (paper Eq. 8 in angle form): delta is the angle at A
  // between AB and AM. Worked with its cosine and sine: no trigonometric call at all.
  double cos_delta = 0.0, sin_delta = 1.0;
  Vec2 u_gamma = Vec2::UnitX();  // l1 = l2 and B on A: the crank may point anywhere; folded leg
  if (dist > 0.0) {
    cos_delta = std::clamp((l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist), -1.0, 1.0);
    sin_delta = std::sqrt(std::max(0.0, 1.0 - cos_delta * cos_delta));
    u_gamma = d / dist;
  }
  // z((M - A) x (B - M)) = z((M - A) x (B - A)) = l1 |AB| sin(gamma - theta): mode sign
  // sigma needs theta = gamma - sigma delta, i.e. u(theta) = R(-sigma delta) u(gamma).
  const double sigma = static_cast<double>(sign);
  s.u_theta = cos_delta * u_gamma - sigma * sin_delta * perp(u_gamma);
  s.elbow_M = base_A + l1 * s.u_theta;
  const Vec2 coupler = platform_B - s.elbow_M;
  const double coupler_norm = coupler.norm();
  s.u_alpha = coupler_norm > 0.0 ? Vec2(coupler / coupler_norm) : Vec2(-s.u_theta);
  s.sin_gap = cross2(s.u_theta, s.u_alpha);
  return s;
}

inline LegRates leg_rates(const Leg& leg, const LegSolution& s, const Vec2& v_B, const Vec2& a_B) {
  // Differentiating A + l1 u(theta) + l2 u(alpha) = B and projecting on u(alpha) and u(theta)
  // eliminates one unknown each: (E u(theta)) . u(alpha) = sin(alpha - theta).
  const double l1 = leg.crank_length;
  const double l2 = leg.coupler_length;
  const Vec2& u_theta = s.u_theta;
  const Vec2& u_alpha = s.u_alpha;
  const double inv_gap = 1.0 / s.sin_gap;
  LegRates r{};
  r.theta_dot = v_B.dot(u_alpha) * inv_gap / l1;
  r.alpha_dot = -v_B.dot(u_theta) * inv_gap / l2;
  const Vec2 rhs = a_B + l1 * r.theta_dot * r.theta_dot * u_theta + l2 * r.alpha_dot * r.alpha_dot * u_alpha;
  r.theta_ddot = rhs.dot(u_alpha) * inv_gap / l1;
  r.alpha_ddot = -rhs.dot(u_theta) * inv_gap / l2;
  return r;
}

inline IkResult inverse_kinematics(const Design& design, const Pose& p, WorkingMode mode, double c, double sn) {
  IkResult ik;
  ik.mode = mode;
  ik.reachable = true;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    s = solve_leg(leg, leg.base(), platform_joint_world(leg, p, c, sn), mode.sign(i));
    if (!s.reachable && ik.reachable) {
      ik.reachable = false;
      ik.failed_leg = i;
      ik.violation = s.violation;
    }
  }
  return ik;
}

namespace detail {
/// Smallest over largest singular value of N (JacobiSVD; out of line, only `inspect` asks for it).
double inverse_condition(const Mat3& N);
}  // namespace detail

inline Jacobians jacobians(const Design& design, const Pose& p, const IkResult& ik, bool with_svd) {
  Jacobians jac;
  Mat3 N;
  double row_norms = 1.0;
  double type1 = 1.0;
  const double inv_length = 1.0 / design.characteristic_length;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    const Vec2 n = s.platform_B - s.elbow_M;  // M_i B_i, Eq. (35)
    const Vec2 e_r = perp(platform_arm(s, p));
    jac.J_p.row(i) << n.x(), n.y(), n.dot(e_r);
    jac.J_theta(i) = leg.crank_length * n.dot(perp(s.u_theta));
    const Vec2& u_alpha = s.u_alpha;
    N.row(i) << u_alpha.x(), u_alpha.y(), u_alpha.dot(e_r) * inv_length;
    row_norms *= N.row(i).norm();
    type1 = std::min(type1, std::abs(s.sin_gap));
  }
  jac.det_Jp = jac.J_p.determinant();
  jac.type1_margin = type1;
  jac.type2_margin = std::min(1.0, std::abs(N.determinant()) / row_norms);
  if (with_svd) jac.type2_inverse_condition = detail::inverse_condition(N);
  return jac;
}

}  // namespace pkmx
