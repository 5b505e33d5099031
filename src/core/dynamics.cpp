#include "core/dynamics.hpp"

namespace pkmx {

LegTaskTerms leg_task_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity) {
  const double l1 = leg.crank_length;
  const double l2 = leg.coupler_length;
  const Vec2 e_r = perp(arm);

  const Vec2& u_theta = s.u_theta;
  const Vec2& u_alpha = s.u_alpha;
  const Vec2 e_theta = perp(u_theta);
  const Vec2 e_alpha = perp(u_alpha);

  // Generalised inertial-minus-gravity forces of the leg's two bodies on (theta_i, alpha_i):
  // Q_k = sum_b [m_b (a_b - g) . d r_b / d q_k + I_b omegadot_b d psi_b / d q_k].
  const double c1 = leg.crank.com * l1;
  double q_theta = leg.crank_inertia_about_base() * rates.theta_ddot - leg.crank.mass * gravity.dot(c1 * e_theta);
  const double c2 = leg.coupler.com * l2;
  const Vec2 a_coupler = l1 * (rates.theta_ddot * e_theta - rates.theta_dot * rates.theta_dot * u_theta) +
                         c2 * (rates.alpha_ddot * e_alpha - rates.alpha_dot * rates.alpha_dot * u_alpha);
  const Vec2 w = leg.coupler.mass * (a_coupler - gravity);
  q_theta += w.dot(l1 * e_theta);
  const double q_alpha = w.dot(c2 * e_alpha) + leg.coupler.inertia * rates.alpha_ddot;

  // delta theta = u_alpha . delta B / (l1 sin), delta alpha = -u_theta . delta B / (l2 sin)
  // (the leg_rates projections), so the leg acts on B with f; delta B = [I, E R cb] delta p.
  const double inv_gap = 1.0 / s.sin_gap;
  const Vec2 f = (q_theta / l1) * inv_gap * u_alpha - (q_alpha / l2) * inv_gap * u_theta;

  LegTaskTerms terms;
  terms.force << f.x(), f.y(), f.dot(e_r);
  const Vec2 n = s.platform_B - s.elbow_M;
  terms.jp_row << n.x(), n.y(), n.dot(e_r);
  terms.j_theta = l1 * n.dot(e_theta);
  return terms;
}

Vec3 platform_task_force(const Design& design, const Vec3& pddot) {
  const double m = design.platform.mass;
  return {m * (pddot.x() - design.gravity.x()), m * (pddot.y() - design.gravity.y()),
          design.platform.inertia * pddot.z()};
}

bool torques_from_task_force(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, Vec3& tau) {
  // J^T tau = F with J = J_theta^-1 J_p  =>  J_p^T y = F, tau = J_theta y. The cofactor rows of
  // J_p are the rows of J_p^-T times det: no pivoting, no division by J_theta.
  const Vec3 r1 = J_p.row(0).transpose();
  const Vec3 r2 = J_p.row(1).transpose();
  const Vec3 r3 = J_p.row(2).transpose();
  const Vec3 c1 = r2.cross(r3);
  const double det = r1.dot(c1);
  if (!(std::abs(det) > 0.0)) return false;
  const double inv_det = 1.0 / det;
  tau << J_theta(0) * c1.dot(F) * inv_det, J_theta(1) * r3.cross(r1).dot(F) * inv_det,
      J_theta(2) * r1.cross(r2).dot(F) * inv_det;
  return true;
}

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
    V -= leg.crank.mass * design.gravity.dot(g_crank) + leg.coupler.mass * design.gravity.dot(g_coupler);
  }
  return V;
}

}  // namespace pkmx
