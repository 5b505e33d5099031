#pragma once
/// @file pose_kernel.hpp
/// The SIMD kernel of the per-pose route (evaluate_pose with the axes at rest): the three legs'
/// inverse kinematics, Jacobian rows, Type II rows, joint rates and virtual-work terms with one
/// leg per lane, and on four-lane targets the rest of the pose too (margins, torque solve).
/// Each lane does exactly the scalar route's operations (kinematics.hxx, dynamics.hxx) in the
/// scalar order, with no fused multiply-add (the kernel is compiled with -ffp-contract=off), so
/// every dispatch target gives the scalar bits. Built with Highway for every target it supports
/// and dispatched at run time, as the per-leg-table kernel is (engine/evaluate_kernel.hpp). What
/// the lanes buy: the divisions and square roots, which dominate a pose, are issued once for
/// three legs instead of once per leg.

#include <cmath>
#include <cstddef>
#include <limits>

#include "core/model.hpp"

namespace pkmx {
struct PoseEvaluation;
}

namespace pkmx::pose_kernel {

/// Lanes of every array: legs 0, 1, 2 and a copy of leg 2 (never read back).
inline constexpr std::size_t kLanes = 4;

/// One design's legs, one per lane, with the per-leg constants the scalar route computes from
/// the Leg (same expressions, so the same bits). Built once per design (pack_legs).
struct alignas(32) LegLanes {
  double base_x[kLanes], base_y[kLanes];  ///< A_i = leg.base()
  double base0_x[kLanes], base0_y[kLanes];  ///< leg.base0: A_i = base0_i + s_i u_i on a moving axis
  double cb_x[kLanes], cb_y[kLanes];      ///< cb_i
  double l1[kLanes], l2[kLanes];
  double reach_max[kLanes];  ///< l1 + l2 + tol (solve_leg's bounds with its tolerance)
  double reach_min[kLanes];  ///< |l1 - l2| - tol
  double crank_mass[kLanes], crank_c1[kLanes], crank_inertia[kLanes];  ///< c1 = com l1; inertia about A_i
  double coupler_mass[kLanes], coupler_c2[kLanes], coupler_inertia[kLanes];
  double carriage_mass[kLanes];
  double rail_x[kLanes], rail_y[kLanes];
  double gravity_x = 0.0, gravity_y = 0.0;
  double inv_length = 1.0;  ///< 1 / characteristic length
  double platform_mass = 0.0, platform_inertia = 0.0;
};

LegLanes pack_legs(const Design& design);

/// One leg's entries of LegLanes: the per-leg constants solve_leg and leg_terms compute from
/// the Leg, with the same expressions (same bits). pack_legs and the kernel share it.
struct LegConstants {
  double base_x, base_y, cb_x, cb_y, l1, l2, reach_max, reach_min;
  double crank_mass, crank_c1, crank_inertia, coupler_mass, coupler_c2, coupler_inertia;
  double carriage_mass, rail_x, rail_y;
};
inline LegConstants leg_constants(const Leg& leg) {
  const double l1 = leg.crank_length;
  const double l2 = leg.coupler_length;
  // solve_leg's bounds, tolerance and comparisons: reach_max = r_max + tol, reach_min = r_min - tol.
  const double r_max = l1 + l2;
  const double tol = 4.0 * std::numeric_limits<double>::epsilon() * r_max;
  const Vec2 base = leg.base();
  return {base.x(),
          base.y(),
          leg.platform_joint.x(),
          leg.platform_joint.y(),
          l1,
          l2,
          r_max + tol,
          std::abs(l1 - l2) - tol,
          leg.crank.mass,
          leg.crank.com * l1,
          leg.crank_inertia_about_base(),
          leg.coupler.mass,
          leg.coupler.com * l2,
          leg.coupler.inertia,
          leg.carriage_mass,
          leg.rail.x(),
          leg.rail.y()};
}

/// The legs' mode signs (+1 or -1, WorkingMode::sign) in lanes, per mode code: a constant the
/// kernel loads directly (no vector load of values just stored one by one).
alignas(32) inline constexpr double kModeSigns[8][kLanes] = {
    {-1, -1, -1, -1}, {+1, -1, -1, -1}, {-1, +1, -1, -1}, {+1, +1, -1, -1},
    {-1, -1, +1, +1}, {+1, -1, +1, +1}, {-1, +1, +1, +1}, {+1, +1, +1, +1}};

/// The pose and its rates, read where they are, with cos and sin of phi by value: each value
/// is loaded alone, so that one just stored is forwarded from the store buffer. (A copy into
/// a struct here let the compiler move two doubles at once, e.g. cos and sin from sincos'
/// two stores: a load spanning two stores cannot be forwarded and waits for them to reach
/// the cache, which stalls the pipeline behind everything before.)
struct PoseInput {
  const double* sigma;  ///< kModeSigns[mode]
  const Pose* pose;
  const Vec3* pdot;
  const Vec3* pddot;
};

/// Per leg (lane): everything the scalar route computes for it. Valid in lanes where regular
/// is 1: the leg reaches B_i (solve_leg's test), |A_i B_i| > 0 and |M_i B_i| > 0; elsewhere
/// the caller takes the scalar route. Rates and forces are meaningless where sin_gap = 0.
struct alignas(32) LegOutput {
  double regular[kLanes];
  double platform_x[kLanes], platform_y[kLanes];  ///< B_i
  double elbow_x[kLanes], elbow_y[kLanes];        ///< M_i
  double u_theta_x[kLanes], u_theta_y[kLanes];
  double u_alpha_x[kLanes], u_alpha_y[kLanes];
  double sin_gap[kLanes];
  double n_x[kLanes], n_y[kLanes], jp_phi[kLanes];  ///< row i of J_p: n_i = B_i - M_i, n_i . E R cb_i
  double j_theta[kLanes];
  double type2_phi[kLanes], type2_row_norm[kLanes];  ///< row i of N: (u_alpha, u_alpha . E R cb / L), |row|
  double theta_dot[kLanes], alpha_dot[kLanes], theta_ddot[kLanes], alpha_ddot[kLanes];
  double force_x[kLanes], force_y[kLanes], force_phi[kLanes];  ///< F_i (LegTaskTerms::force)
  double axis_load[kLanes], along[kLanes];                     ///< LegAxisTerms
};

/// evaluate_pose with the axes at rest at one pose (in), the legs in lanes: every field of the
/// evaluation, the scalar route's bits, but ik.mode and the SVD measure (the caller's). packed:
/// the design's lanes (pack_legs), or nullptr to have the kernel read the design's legs and put
/// them in lanes in registers (leg_constants' expressions): pack_legs' scalar stores, read back
/// at once as vectors, could not be forwarded by the store buffer. A default PoseEvaluation
/// (ik.reachable false) where a leg is not regular (LegOutput::regular): the caller then takes
/// the scalar route.
PoseEvaluation evaluate_pose(const Design& design, const LegLanes* packed, const PoseInput& in, double cos_phi,
                             double sin_phi);

/// The part of evaluate_pose after the legs in plain doubles from the legs' lanes, all of them
/// regular (for targets with fewer than four lanes of doubles): fills ev but ik.mode and the
/// SVD measure.
void assemble(const Design& design, const Vec3& pddot, const LegOutput& out, PoseEvaluation& ev);

/// Poses per block of evaluate_poses: a multiple of every target's lane count.
inline constexpr std::size_t kBlock = 32;

/// A block of poses along a trajectory, one per lane. Lanes from count up to the next multiple
/// of 8 must hold a valid pose (e.g. a copy of the last): they are evaluated and ignored.
struct alignas(64) PoseBlock {
  double x[kBlock], y[kBlock], cos_phi[kBlock], sin_phi[kBlock];
  double xd[kBlock], yd[kBlock], phid[kBlock];
  double xdd[kBlock], ydd[kBlock], phidd[kBlock];
  std::size_t count = 0;
};

/// Per pose of a block: what a batch run keeps of evaluate_pose (the margins, det J_p and tau),
/// bit for bit, where regular is 1 (every leg regular, LegOutput::regular); elsewhere the caller
/// takes the scalar route. tau is meaningful only where both margins exceed kSingularMargin.
struct alignas(64) PoseSummary {
  double regular[kBlock];
  double type1_margin[kBlock], type2_margin[kBlock], det_Jp[kBlock];
  double tau0[kBlock], tau1[kBlock], tau2[kBlock];
};

/// Evaluates the poses of a block in one working mode (sigma: the three legs' mode signs),
/// lanes across the poses: the same bits as evaluate_pose and the scalar route.
void evaluate_poses(const LegLanes& legs, const double* sigma, const PoseBlock& in, PoseSummary& out);

/// The linear axes along a block of poses (online redundancy): per leg i and pose k the axis
/// position s (the leg's offset at that pose), its rate and acceleration (AxisMotion). Lanes
/// from count up to the next multiple of 8 must hold valid values, as in PoseBlock.
struct alignas(64) AxisBlock {
  double s[3][kBlock], s_dot[3][kBlock], s_ddot[3][kBlock];
};

/// Per leg i and pose k of a block with moving axes, beside its PoseSummary: the axis force F_i
/// (PoseEvaluation::force), the crank rate thetadot_i (JointRates, moving-base rates) and
/// u(theta_i) (LegSolution::u_theta), the scalar route's bits where the summary's regular is 1
/// and both margins exceed kSingularMargin (force: 0 where tau is).
struct alignas(64) MovingSummary {
  double force[3][kBlock], theta_dot[3][kBlock], u_theta_x[3][kBlock], u_theta_y[3][kBlock];
};

/// evaluate_poses with the linear axes moving: the bases A_i = base0_i + s_i u_i of each pose
/// and the moving-base terms of evaluate_pose_scalar with AxisMotion (leg_rates with v_A, a_A;
/// leg_terms<true, true>), lanes across the poses: the scalar route's bits.
void evaluate_moving_poses(const LegLanes& legs, const double* sigma, const PoseBlock& in, const AxisBlock& axes,
                           PoseSummary& out, MovingSummary& moving);

/// AxisPathTable::at_block's sums in lanes: for j < count (read and written up to count rounded
/// up to the lane count, at most 64), acc0[j] = sum over q in [lo, hi), in increasing q from +0,
/// of w[q stride + j] (values[q] - ref[j]); acc1 and acc2 the same with the rows k + q and
/// 2k + q of w.
void path_sums(const double* w, std::size_t stride, std::size_t k, int lo, int hi, const double* values,
               const double* ref, std::size_t count, double* acc0, double* acc1, double* acc2);

/// Name of the target evaluate_pose dispatches to now (e.g. "AVX2").
const char* dispatch_target_name();

}  // namespace pkmx::pose_kernel
