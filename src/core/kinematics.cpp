#include "core/kinematics.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cstdio>
#include <limits>

namespace pkmx {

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

namespace detail {

double inverse_condition(const Mat3& N) {
  const Eigen::JacobiSVD<Mat3> svd(N);
  const Vec3& sv = svd.singularValues();
  return sv(0) > 0.0 ? sv(2) / sv(0) : 0.0;
}

}  // namespace detail

std::array<IkResult, 8> inverse_kinematics_all(const Design& design, const Pose& p) {
  std::array<IkResult, 8> out;
  for (const WorkingMode mode : all_working_modes()) out[mode.bits] = inverse_kinematics(design, p, mode);
  return out;
}

namespace {

/// One body for both joint_rates: kMoving adds the bases' motion (v_A = sdot u, a_A = sddot u);
/// without it, leg_rates' fixed-base arithmetic (the axes' rates are not read).
template <bool kMoving>
JointRates joint_rates_of(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                          const IkResult& ik, const AxisMotion& axes) {
  JointRates rates;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    Vec2 v_B, a_B;
    platform_joint_motion(platform_arm(s, p), pdot, pddot, v_B, a_B);
    LegRates r;
    if constexpr (kMoving) {
      r = leg_rates(leg, s, v_B, a_B, axes.s_dot(i) * leg.rail, axes.s_ddot(i) * leg.rail);
    } else {
      r = leg_rates(leg, s, v_B, a_B);
    }
    rates.theta_dot(i) = r.theta_dot;
    rates.alpha_dot(i) = r.alpha_dot;
    rates.theta_ddot(i) = r.theta_ddot;
    rates.alpha_ddot(i) = r.alpha_ddot;
  }
  return rates;
}

}  // namespace

JointRates joint_rates(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                       const IkResult& ik) {
  return joint_rates_of<false>(design, p, pdot, pddot, ik, AxisMotion{});
}

JointRates joint_rates(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                       const IkResult& ik, const AxisMotion& axes) {
  return joint_rates_of<true>(design, p, pdot, pddot, ik, axes);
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
