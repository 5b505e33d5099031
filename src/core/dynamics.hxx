#pragma once
/// @file dynamics.hxx
/// Inline definitions of the per-leg virtual-work terms and the torque solve declared in
/// dynamics.hpp: the per-pose route and the per-leg tables inline the same body (same bits,
/// no call per leg).

#include <cmath>

namespace pkmx {

namespace detail {

/// One body of code for the fixed-base and the moving-base leg terms. kBaseMoves = false is the
/// offline arithmetic; kBaseMoves = true adds the base acceleration a_A (terms that are exactly
/// +0.0 when a_A = 0, so the task part is then bitwise the offline one). kAxisLoad adds the
/// axis load and dtheta/ds (LegAxisTerms).
template <bool kBaseMoves, bool kAxisLoad>
inline LegTaskTerms leg_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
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

}  // namespace detail

inline LegTaskTerms leg_task_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity) {
  return detail::leg_terms<false, false>(leg, s, arm, rates, gravity, Vec2::Zero(), nullptr, nullptr);
}

inline LegAxisTerms leg_axis_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity, const Vec2& a_A) {
  LegAxisTerms out;
  out.task = detail::leg_terms<true, true>(leg, s, arm, rates, gravity, a_A, &out.axis_load, &out.coupler_along_rail);
  return out;
}

inline LegAxisTerms leg_axis_terms_at_rest(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                                    const Vec2& gravity) {
  LegAxisTerms out;
  out.task = detail::leg_terms<false, true>(leg, s, arm, rates, gravity, Vec2::Zero(), &out.axis_load, &out.coupler_along_rail);
  return out;
}

inline Vec3 platform_task_force(const Design& design, const Vec3& pddot) {
  const double m = design.platform.mass;
  return {m * (pddot.x() - design.gravity.x()), m * (pddot.y() - design.gravity.y()),
          design.platform.inertia * pddot.z()};
}

namespace detail {

/// J_p^T y = F by cofactors: y = cf * inv_det, the cofactor rows of J_p being the rows of
/// J_p^-T times det (no pivoting). False for a singular J_p.
inline bool cofactor_solve(const Mat3& J_p, const Vec3& F, Vec3& cf, double& inv_det) {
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

}  // namespace detail

namespace detail {

/// The torque solve both callers share: y = J_p^-T F as cf * inv_det (cofactor_solve), then
/// tau_i = (J_theta_i cf_i) inv_det. False (tau untouched) for a singular J_p.
inline bool cofactor_torques(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, Vec3& tau, Vec3& cf,
                             double& inv_det) {
  if (!cofactor_solve(J_p, F, cf, inv_det)) return false;
  tau << J_theta(0) * cf(0) * inv_det, J_theta(1) * cf(1) * inv_det, J_theta(2) * cf(2) * inv_det;
  return true;
}

}  // namespace detail

inline bool torques_from_task_force(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, Vec3& tau) {
  // J^T tau = F with J = J_theta^-1 J_p  =>  J_p^T y = F, tau = J_theta y (no division by
  // J_theta). The product is taken as (J_theta_i cf_i) inv_det, the arithmetic both callers share.
  Vec3 cf;
  double inv_det = 0.0;
  return detail::cofactor_torques(J_p, J_theta, F, tau, cf, inv_det);
}

inline bool torques_and_axis_forces(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, const Vec3& load,
                             const Vec3& along, Vec3& tau, Vec3& force) {
  // As torques_from_task_force (the same arithmetic for tau), keeping y = J_p^-T F: with
  // tau_i = J_theta_i y_i, J_theta_i = l1 |n_i| sin(alpha - theta) and dtheta_i/ds_i =
  // -u(alpha) . u_i / (l1 sin(alpha - theta)), tau_i dtheta_i/ds_i = -y_i n_i . u_i, so
  // F_i = load_i + y_i n_i . u_i: no division.
  Vec3 cf;
  double inv_det = 0.0;
  if (!detail::cofactor_torques(J_p, J_theta, F, tau, cf, inv_det)) return false;
  force = load + (cf * inv_det).cwiseProduct(along);
  return true;
}

}  // namespace pkmx
