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
LegTaskTerms leg_task_terms(const Leg& leg, const LegSolution& s, const Vec2& arm, const LegRates& rates,
                            const Vec2& gravity);

/// Platform wrench F_platform = [m (a_C - g); I phidd].
Vec3 platform_task_force(const Design& design, const Vec3& pddot);

/// Solves J_p^T y = F, tau = J_theta y (virtual work: tau . thetadot = F . pdot for every pdot).
/// Returns false (tau untouched) when |det J_p| is zero.
bool torques_from_task_force(const Mat3& J_p, const Vec3& J_theta, const Vec3& F, Vec3& tau);

/// Virtual-work (D'Alembert) formulation. Requires reachable IK and no exact singularity.
Vec3 inverse_dynamics_virtual_work(const Design& design, const Pose& p, const Vec3& pdot,
                                   const Vec3& pddot, const IkResult& ik);

/// The paper's route (Eqs. 18-25): Lagrangian in q = (theta_1..3, alpha_1..3, phi) with the loop
/// constraints eta (Eqs. 26-29) closing legs 1 and 3 onto leg 2, projected with J_q_theta.
/// Independent of the virtual-work route; used to verify it.
Vec3 inverse_dynamics_lagrange(const Design& design, const Pose& p, const Vec3& pdot,
                               const Vec3& pddot, const IkResult& ik);

/// Total kinetic energy (J) of the machine moving with platform velocity pdot at pose p.
double kinetic_energy(const Design& design, const Pose& p, const Vec3& pdot, const IkResult& ik);

/// Total potential energy of gravity (J), zero at the origin.
double potential_energy(const Design& design, const Pose& p, const IkResult& ik);

}  // namespace pkmx
