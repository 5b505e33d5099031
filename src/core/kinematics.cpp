#include "core/kinematics.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdio>
#include <limits>

namespace pkmx {

LegSolution solve_leg(const Leg& leg, const Vec2& base_A, const Vec2& platform_B, int sign) {
  LegSolution s;
  s.base_A = base_A;
  s.platform_B = platform_B;
  const double l1 = leg.crank_length;
  const double l2 = leg.coupler_length;
  const Vec2 d = platform_B - base_A;
  const double dist = d.norm();
  const double r_min = std::abs(l1 - l2);
  const double r_max = l1 + l2;
  // A tolerance of a few ulps of the leg's size keeps exactly stretched legs (dist = l1 + l2
  // computed with rounding) reachable; they are then Type I singular, which is what they are.
  const double tol = 4.0 * std::numeric_limits<double>::epsilon() * r_max;
  // Written so that a NaN distance (a NaN pose) is unreachable, not silently reachable.
  if (!(dist <= r_max + tol && dist >= r_min - tol)) {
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

std::string IkResult::reason() const {
  if (reachable) return "";
  const LegSolution& s = legs[static_cast<std::size_t>(failed_leg)];
  const double dist = (s.platform_B - s.base_A).norm();
  const int n = failed_leg + 1;
  char buf[160];
  if (s.too_far) {
    std::snprintf(buf, sizeof buf, "leg %d out of reach by %.6g m (|A%dB%d| = %.6g m > l1 + l2 = %.6g m)", n,
                  violation, n, n, dist, dist - violation);
  } else {
    std::snprintf(buf, sizeof buf, "leg %d out of reach by %.6g m (|A%dB%d| = %.6g m < |l1 - l2| = %.6g m)", n,
                  violation, n, n, dist, dist + violation);
  }
  return buf;
}

IkResult inverse_kinematics(const Design& design, const Pose& p, WorkingMode mode) {
  return inverse_kinematics(design, p, mode, std::cos(p.z()), std::sin(p.z()));
}

IkResult inverse_kinematics(const Design& design, const Pose& p, WorkingMode mode, double c, double sn) {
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

std::array<IkResult, 8> inverse_kinematics_all(const Design& design, const Pose& p) {
  std::array<IkResult, 8> out;
  for (const WorkingMode mode : all_working_modes()) out[mode.bits] = inverse_kinematics(design, p, mode);
  return out;
}

Jacobians jacobians(const Design& design, const Pose& p, const IkResult& ik, bool with_svd) {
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
  if (with_svd) {
    const Eigen::JacobiSVD<Mat3> svd(N);
    const Vec3& sv = svd.singularValues();
    jac.type2_inverse_condition = sv(0) > 0.0 ? sv(2) / sv(0) : 0.0;
  }
  return jac;
}

LegRates leg_rates(const Leg& leg, const LegSolution& s, const Vec2& v_B, const Vec2& a_B) {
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

JointRates joint_rates(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                       const IkResult& ik) {
  JointRates rates;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    Vec2 v_B, a_B;
    platform_joint_motion(platform_arm(s, p), pdot, pddot, v_B, a_B);
    const LegRates r = leg_rates(leg, s, v_B, a_B);
    rates.theta_dot(i) = r.theta_dot;
    rates.alpha_dot(i) = r.alpha_dot;
    rates.theta_ddot(i) = r.theta_ddot;
    rates.alpha_ddot(i) = r.alpha_ddot;
  }
  return rates;
}

JointRates joint_rates(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                       const IkResult& ik, const AxisMotion& axes) {
  JointRates rates;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    Vec2 v_B, a_B;
    platform_joint_motion(platform_arm(s, p), pdot, pddot, v_B, a_B);
    const LegRates r = leg_rates(leg, s, v_B, a_B, axes.s_dot(i) * leg.rail, axes.s_ddot(i) * leg.rail);
    rates.theta_dot(i) = r.theta_dot;
    rates.alpha_dot(i) = r.alpha_dot;
    rates.theta_ddot(i) = r.theta_ddot;
    rates.alpha_ddot(i) = r.alpha_ddot;
  }
  return rates;
}

std::optional<Pose> forward_kinematics(const Design& design, const Vec3& theta, const Pose& guess, double tol,
                                       int max_iter) {
  std::array<Vec2, 3> elbow;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    elbow[static_cast<std::size_t>(i)] = leg.base() + leg.crank_length * unit_at(theta(i));
  }
  Pose p = guess;
  for (int iter = 0; iter < max_iter; ++iter) {
    Vec3 residual;
    Mat3 jacobian;
    double worst = 0.0;
    for (int i = 0; i < 3; ++i) {
      const Leg& leg = design.legs[static_cast<std::size_t>(i)];
      const Vec2 r = rotate(p.z(), leg.platform_joint);
      const Vec2 n = Vec2(p.x(), p.y()) + r - elbow[static_cast<std::size_t>(i)];
      const double l2 = leg.coupler_length;
      // |n|^2 - l2^2, divided by 2 l2 so the residual reads as a distance (m).
      residual(i) = (n.squaredNorm() - l2 * l2) / (2.0 * l2);
      jacobian.row(i) << n.x() / l2, n.y() / l2, n.dot(perp(r)) / l2;
      worst = std::max(worst, std::abs(residual(i)));
    }
    if (worst < tol) return p;
    const Eigen::PartialPivLU<Mat3> lu(jacobian);
    if (!(std::abs(jacobian.determinant()) > 0.0)) return std::nullopt;
    p -= lu.solve(residual);
    if (!p.allFinite()) return std::nullopt;
  }
  return std::nullopt;
}

}  // namespace pkmx
