#include "core/dynamics.hpp"

namespace pkmx {

Vec3 inverse_dynamics_virtual_work(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                                   const IkResult& ik) {
  Vec3 F = platform_task_force(design, pddot);
  Mat3 J_p;
  Vec3 J_theta;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    const Vec2 arm = platform_arm(s, p);
    Vec2 v_B, a_B;
    platform_joint_motion(arm, pdot, pddot, v_B, a_B);
    const LegTaskTerms t = leg_task_terms(leg, s, arm, leg_rates(leg, s, v_B, a_B), design.gravity);
    F += t.force;
    J_p.row(i) = t.jp_row.transpose();
    J_theta(i) = t.j_theta;
  }
  Vec3 tau = Vec3::Zero();
  torques_from_task_force(J_p, J_theta, F, tau);
  return tau;
}

Vec3 inverse_dynamics_virtual_work(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                                   const IkResult& ik, const AxisMotion& axes, Vec3& force) {
  Vec3 F = platform_task_force(design, pddot);
  Mat3 J_p;
  Vec3 J_theta, load, along;
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    const Vec2 arm = platform_arm(s, p);
    Vec2 v_B, a_B;
    platform_joint_motion(arm, pdot, pddot, v_B, a_B);
    const Vec2 v_A = axes.s_dot(i) * leg.rail;
    const Vec2 a_A = axes.s_ddot(i) * leg.rail;
    const LegAxisTerms t = leg_axis_terms(leg, s, arm, leg_rates(leg, s, v_B, a_B, v_A, a_A), design.gravity, a_A);
    F += t.task.force;
    J_p.row(i) = t.task.jp_row.transpose();
    J_theta(i) = t.task.j_theta;
    load(i) = t.axis_load;
    along(i) = t.coupler_along_rail;
  }
  Vec3 tau = Vec3::Zero();
  force.setZero();
  torques_and_axis_forces(J_p, J_theta, F, load, along, tau, force);
  return tau;
}

double kinetic_energy(const Design& design, const Pose& p, const Vec3& pdot, const IkResult& ik,
                      const AxisMotion& axes) {
  const JointRates rates = joint_rates(design, p, pdot, Vec3::Zero(), ik, axes);
  double T = 0.5 * design.platform.mass * (pdot.x() * pdot.x() + pdot.y() * pdot.y()) +
             0.5 * design.platform.inertia * pdot.z() * pdot.z();
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    const double td = rates.theta_dot(i);
    const double ad = rates.alpha_dot(i);
    const Vec2 v_A = axes.s_dot(i) * leg.rail;
    const Vec2 v_crank = v_A + leg.crank.com * leg.crank_length * td * perp(s.u_theta);
    const Vec2 v_coupler = v_A + leg.crank_length * td * perp(s.u_theta) +
                           leg.coupler.com * leg.coupler_length * ad * perp(s.u_alpha);
    T += 0.5 * (leg.crank.inertia + leg.rotor_inertia) * td * td + 0.5 * leg.crank.mass * v_crank.squaredNorm() +
         0.5 * leg.coupler.mass * v_coupler.squaredNorm() + 0.5 * leg.coupler.inertia * ad * ad +
         0.5 * leg.carriage_mass * v_A.squaredNorm();
  }
  return T;
}

double kinetic_energy(const Design& design, const Pose& p, const Vec3& pdot, const IkResult& ik) {
  const JointRates rates = joint_rates(design, p, pdot, Vec3::Zero(), ik);
  double T = 0.5 * design.platform.mass * (pdot.x() * pdot.x() + pdot.y() * pdot.y()) +
             0.5 * design.platform.inertia * pdot.z() * pdot.z();
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    const double td = rates.theta_dot(i);
    const double ad = rates.alpha_dot(i);
    const Vec2 v_coupler = leg.crank_length * td * perp(s.u_theta) +
                           leg.coupler.com * leg.coupler_length * ad * perp(s.u_alpha);
    T += 0.5 * leg.crank_inertia_about_base() * td * td + 0.5 * leg.coupler.mass * v_coupler.squaredNorm() +
         0.5 * leg.coupler.inertia * ad * ad;
  }
  return T;
}

double potential_energy(const Design& design, const Pose& p, const IkResult& ik) {
  double V = -design.platform.mass * design.gravity.dot(Vec2(p.x(), p.y()));
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    const Vec2 g_crank = s.base_A + leg.crank.com * leg.crank_length * s.u_theta;
    const Vec2 g_coupler = s.elbow_M + leg.coupler.com * leg.coupler_length * s.u_alpha;
    V -= leg.crank.mass * design.gravity.dot(g_crank) + leg.coupler.mass * design.gravity.dot(g_coupler) +
         leg.carriage_mass * design.gravity.dot(s.base_A);
  }
  return V;
}

}  // namespace pkmx
