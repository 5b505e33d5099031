#include "core/evaluate.hpp"

#include <cstdio>

namespace pkmx {

const char* to_string(PoseStatus status) {
  switch (status) {
    case PoseStatus::ok: return "ok";
    case PoseStatus::unreachable: return "unreachable";
    case PoseStatus::type1_singular: return "type1_singular";
    case PoseStatus::type2_singular: return "type2_singular";
  }
  return "unknown";
}

std::string PoseEvaluation::reason() const {
  char buf[160];
  switch (status) {
    case PoseStatus::ok: return "";
    case PoseStatus::unreachable: return ik.reason();
    case PoseStatus::type1_singular:
      std::snprintf(buf, sizeof buf, "Type I singularity: a leg is straight or folded (type1_margin = %.3g)",
                    jac.type1_margin);
      return buf;
    case PoseStatus::type2_singular:
      std::snprintf(buf, sizeof buf, "Type II singularity: J_p is singular (type2_margin = %.3g)", jac.type2_margin);
      return buf;
  }
  return "";
}

namespace {

/// The per-leg part of evaluate_pose: joint rates, task forces and axis loads. kMoving = false
/// is the offline arithmetic (the axes' rates are not read).
template <bool kMoving>
inline void leg_loop(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                     const AxisMotion& axes, PoseEvaluation& ev, Vec3& F, Vec3& load, Vec3& along) {
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ev.ik.legs[static_cast<std::size_t>(i)];
    const Vec2 arm = platform_arm(s, p);
    Vec2 v_B, a_B;
    platform_joint_motion(arm, pdot, pddot, v_B, a_B);
    if constexpr (kMoving) {
      const Vec2 a_A = axes.s_ddot(i) * leg.rail;
      const LegRates r = leg_rates(leg, s, v_B, a_B, axes.s_dot(i) * leg.rail, a_A);
      ev.rates.theta_dot(i) = r.theta_dot;
      ev.rates.alpha_dot(i) = r.alpha_dot;
      ev.rates.theta_ddot(i) = r.theta_ddot;
      ev.rates.alpha_ddot(i) = r.alpha_ddot;
      const LegAxisTerms t = leg_axis_terms(leg, s, arm, r, design.gravity, a_A);
      F += t.task.force;
      load(i) = t.axis_load;
      along(i) = t.coupler_along_rail;
    } else {
      const LegRates r = leg_rates(leg, s, v_B, a_B);
      ev.rates.theta_dot(i) = r.theta_dot;
      ev.rates.alpha_dot(i) = r.alpha_dot;
      ev.rates.theta_ddot(i) = r.theta_ddot;
      ev.rates.alpha_ddot(i) = r.alpha_ddot;
      const LegAxisTerms t = leg_axis_terms_at_rest(leg, s, arm, r, design.gravity);
      F += t.task.force;
      load(i) = t.axis_load;
      along(i) = t.coupler_along_rail;
    }
  }
}

}  // namespace

PoseEvaluation evaluate_pose(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                             WorkingMode mode, bool with_svd, const AxisMotion* axes) {
  PoseEvaluation ev;
  ev.ik = inverse_kinematics(design, p, mode);
  if (!ev.ik.reachable) {
    ev.status = PoseStatus::unreachable;
    return ev;
  }
  ev.jac = jacobians(design, p, ev.ik, with_svd);
  if (ev.jac.type1_margin <= kSingularMargin) {
    ev.status = PoseStatus::type1_singular;
    return ev;
  }
  if (ev.jac.type2_margin <= kSingularMargin) {
    ev.status = PoseStatus::type2_singular;
    return ev;
  }
  ev.status = PoseStatus::ok;
  // The same steps as inverse_dynamics_virtual_work, keeping the joint rates and reusing the
  // Jacobians already computed. Axes at rest (nullptr): the offline arithmetic plus the axis
  // loads. Zero axis rates take the moving-base terms, which then add exactly +0.0: the same
  // torques bit for bit (tested).
  Vec3 F = platform_task_force(design, pddot);
  Vec3 load, along;
  if (axes) {
    leg_loop<true>(design, p, pdot, pddot, *axes, ev, F, load, along);
  } else {
    leg_loop<false>(design, p, pdot, pddot, AxisMotion{}, ev, F, load, along);
  }
  torques_and_axis_forces(ev.jac.J_p, ev.jac.J_theta, F, load, along, ev.tau, ev.force);
  return ev;
}

}  // namespace pkmx
