#pragma once
/// @file dynamics.hpp
/// Inverse dynamics of the planar 3RRR: motor torques tau (N m, the torque each motor applies
/// to its crank, positive counter-clockwise) for a platform motion (p, pdot, pddot).
/// Bodies: three cranks (rotating about their fixed base joints, plus rotor inertia), three
/// couplers (general planar motion), the platform with payload (centre of mass at C).
/// Optional uniform gravity in the plane.

#include "core/kinematics.hpp"
#include "core/model.hpp"

namespace pkmx {

/// Task-space inertial-minus-gravity wrench contributed by one leg's crank and coupler, and the
/// leg's row of J_p and J_theta: everything the leg brings to J^T tau = sum_i F_i + F_platform.
/// Depends only on the leg (its base, lengths, inertia, mode) and the motion of its platform
/// joint, so batch runs compute it once per leg and offset value.
struct LegTaskTerms {
  Vec3 jp_row = Vec3::Zero();   ///< row i of J_p
  double j_theta = 0.0;         ///< J_theta_ii
  Vec3 force = Vec3::Zero();    ///< F_i, N and N m (generalised force on (x, y, phi))
};

/// Virtual-work terms of one leg with platform arm r = R(phi) cb_i, from its joint rates
/// (leg_rates). Requires s.sin_gap != 0.
inline LegTaskTerms leg_task_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity);

/// With a moving base (online redundancy): the leg's task terms plus what it brings to its
/// linear axis. By virtual work over (delta p, delta s), with Q_A = sum of m_b (a_b - g) over the
/// crank, the coupler and the carriage (all translate with A_i) and f the leg's force on B_i:
///   F_i = axis_load_i - tau_i dtheta_i/ds_i,  axis_load_i = (Q_A - f) . u_i,
/// computed as F_i = axis_load_i + y_i n_i . u_i with y = J_p^-T F (torques_and_axis_forces).
struct LegAxisTerms {
  LegTaskTerms task;
  double axis_load = 0.0;           ///< N: generalised inertial-minus-gravity force of the leg on s_i
  double coupler_along_rail = 0.0;  ///< m: n_i . u_i, n_i = B_i - M_i
};

/// rates must be the moving-base rates (leg_rates with v_A, a_A); a_A = sddot_i u_i. With
/// a_A = 0 the task part equals leg_task_terms' to the last bit.
inline LegAxisTerms leg_axis_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity, const Vec2& a_A);
/// The same with the axis at rest (a_A = 0): the offline arithmetic plus the axis load.
inline LegAxisTerms leg_axis_terms_at_rest(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                                    const Vec2& gravity);

/// Platform wrench F_platform = [m (a_C - g); I phidd].
inline Vec3 platform_task_force(const Design& design, const Vec3& pddot);

/// Solves J_p^T y = F, tau = J_theta y (virtual work: tau . thetadot = F . pdot for every pdot).
/// Returns false (tau untouched) when |det J_p| is zero.
inline bool torques_from_task_force(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, Vec3& tau);

/// torques_from_task_force plus the axis forces F_i = load_i + y_i along_i (LegAxisTerms).
inline bool torques_and_axis_forces(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, const Vec3& load,
                             const Vec3& along, Vec3& tau, Vec3& force);

/// Virtual-work (D'Alembert) formulation. Requires reachable IK and no exact singularity.
Vec3 inverse_dynamics_virtual_work(const Design& design, const Pose& p, const Vec3& pdot,
                                   const Vec3& pddot, const IkResult& ik);

/// Virtual work with moving linear axes (positions: the legs' offsets; rates: axes): returns
/// tau and writes the linear-motor forces F (N, on each carriage, positive along +u_i). With the
/// axes at rest tau is the offline torque and F the force that holds each carriage.
Vec3 inverse_dynamics_virtual_work(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                                   const IkResult& ik, const AxisMotion& axes, Vec3& force);

/// The paper's route (Eqs. 18-25): Lagrangian in q = (theta_1..3, alpha_1..3, phi) with the loop
/// constraints eta (Eqs. 26-29) closing legs 1 and 3 onto leg 2, projected with J_q_theta.
/// Independent of the virtual-work route; used to verify it.
Vec3 inverse_dynamics_lagrange(const Design& design, const Pose& p, const Vec3& pdot,
                               const Vec3& pddot, const IkResult& ik);

/// The paper's route extended to moving axes: q = (theta, alpha, phi, s), the actuated
/// coordinates (theta, s), J_q_a = [I; -(d eta/d psi)^-1 d eta/d(theta, s)], carriages as point
/// masses on the rails; [tau; F] = J_q_a^T (M qddot + C qdot + g_q). Writes F, returns tau.
Vec3 inverse_dynamics_lagrange(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                               const IkResult& ik, const AxisMotion& axes, Vec3& force);

/// Total kinetic energy (J) of the machine moving with platform velocity pdot at pose p.
double kinetic_energy(const Design& design, const Pose& p, const Vec3& pdot, const IkResult& ik);

/// Same with the linear axes moving: carriages, cranks and couplers carried by the bases.
double kinetic_energy(const Design& design, const Pose& p, const Vec3& pdot, const IkResult& ik,
                      const AxisMotion& axes);

/// Total potential energy of gravity (J), zero at the origin; carriages included.
double potential_energy(const Design& design, const Pose& p, const IkResult& ik);

}  // namespace pkmx

#include "core/dynamics.hxx"
