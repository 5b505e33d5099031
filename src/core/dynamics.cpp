#include "core/dynamics.hpp"

namespace pkmx {

namespace {

/// One body of code for the fixed-base and the moving-base leg terms. kBaseMoves = false is the
/// offline arithmetic; kBaseMoves = true adds the base acceleration a_A (terms that are exactly
/// +0.0 when a_A = 0, so the task part is then bitwise the offline one). kAxisLoad adds the
/// axis load and dtheta/ds (LegAxisTerms).
template <bool kBaseMoves, bool kAxisLoad>
LegTaskTerms leg_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                       const Vec2& gravity, const Vec2& a_A, double* axis_load, double* along) {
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
  Vec2 a_coupler = l1 * (rates.theta_ddot * e_theta - rates.theta_dot * rates.theta_dot * u_theta) +
                   c2 * (rates.alpha_ddot * e_alpha - rates.alpha_dot * rates.alpha_dot * u_alpha);
  if constexpr (kBaseMoves) {
    // The crank's centre of mass also moves with A: m1 a_A . (c1 E u(theta)) on theta.
    q_theta += leg.crank.mass * a_A.dot(c1 * e_theta);
    a_coupler += a_A;
  }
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
  if constexpr (kAxisLoad) {
    // With the base free, delta theta and delta alpha see delta B - delta A: the bodies' virtual
    // work is f . delta B + (Q_A - f) . delta A, delta A = u delta s.
    Vec2 a_crank = c1 * (rates.theta_ddot * e_theta - rates.theta_dot * rates.theta_dot * u_theta);
    Vec2 q_A = leg.crank.mass * (a_crank - gravity) + w - leg.carriage_mass * gravity;
    if constexpr (kBaseMoves) q_A += (leg.crank.mass + leg.carriage_mass) * a_A;
    *axis_load = (q_A - f).dot(leg.rail);
    *along = n.dot(leg.rail);
  }
  return terms;
}

}  // namespace

LegTaskTerms leg_task_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity) {
  return leg_terms<false, false>(leg, s, arm, rates, gravity, Vec2::Zero(), nullptr, nullptr);
}

LegAxisTerms leg_axis_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity, const Vec2& a_A) {
  LegAxisTerms out;
  out.task = leg_terms<true, true>(leg, s, arm, rates, gravity, a_A, &out.axis_load, &out.coupler_along_rail);
  return out;
}

LegAxisTerms leg_axis_terms_at_rest(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                                    const Vec2& gravity) {
  LegAxisTerms out;
  out.task = leg_terms<false, true>(leg, s, arm, rates, gravity, Vec2::Zero(), &out.axis_load, &out.coupler_along_rail);
  return out;
}

Vec3 platform_task_force(const Design& design, const Vec3& pddot) {
  const double m = design.platform.mass;
  return {m * (pddot.x() - design.gravity.x()), m * (pddot.y() - design.gravity.y()),
          design.platform.inertia * pddot.z()};
}

namespace {

/// J_p^T y = F by cofactors: y = cf * inv_det, the cofactor rows of J_p being the rows of
/// J_p^-T times det (no pivoting). False for a singular J_p.
bool cofactor_solve(const Mat3& J_p, const Vec3& F, Vec3& cf, double& inv_det) {
  const Vec3 r1 = J_p.row(0).transpose();
  const Vec3 r2 = J_p.row(1).transpose();
  const Vec3 r3 = J_p.row(2).transpose();
  const Vec3 c1 = r2.cross(r3);
  const double det = r1.dot(c1);
  if (!(std::abs(det) > 0.0)) return false;
  inv_det = 1.0 / det;
  cf << c1.dot(F), r3.cross(r1).dot(F), r1.cross(r2).dot(F);
  return true;
}

}  // namespace

bool torques_from_task_force(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, Vec3& tau) {
  // J^T tau = F with J = J_theta^-1 J_p  =>  J_p^T y = F, tau = J_theta y (no division by
  // J_theta). The product is taken as (J_theta_i cf_i) inv_det, the arithmetic both callers share.
  Vec3 cf;
  double inv_det = 0.0;
  if (!cofactor_solve(J_p, F, cf, inv_det)) return false;
  tau << J_theta(0) * cf(0) * inv_det, J_theta(1) * cf(1) * inv_det, J_theta(2) * cf(2) * inv_det;
  return true;
}

bool torques_and_axis_forces(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, const Vec3& load,
                             const Vec3& along, Vec3& tau, Vec3& force) {
  // As torques_from_task_force (the same arithmetic for tau), keeping y = J_p^-T F: with
  // tau_i = J_theta_i y_i, J_theta_i = l1 |n_i| sin(alpha - theta) and dtheta_i/ds_i =
  // -u(alpha) . u_i / (l1 sin(alpha - theta)), tau_i dtheta_i/ds_i = -y_i n_i . u_i, so
  // F_i = load_i + y_i n_i . u_i: no division.
  Vec3 cf;
  double inv_det = 0.0;
  if (!cofactor_solve(J_p, F, cf, inv_det)) return false;
  tau << J_theta(0) * cf(0) * inv_det, J_theta(1) * cf(1) * inv_det, J_theta(2) * cf(2) * inv_det;
  force = load + (cf * inv_det).cwiseProduct(along);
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
