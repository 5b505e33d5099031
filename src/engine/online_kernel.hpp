#pragma once
/// @file online_kernel.hpp
/// The parts of the online evaluation's per-sample reduction (engine/online.cpp's OnlineReducer
/// and MetricsAccumulator::sample_block) that do not depend on the order of the samples, in SIMD
/// lanes across the samples of a kernel block: minima, maxima, the first sample of each
/// condition, the signs of det J_p, and each sample's weighted power. What does depend on the
/// order (the sums of squares, the energy, the place of the peak) stays with the caller, in
/// sample order. Built with Highway for every target it supports and dispatched at run time, as
/// the pose kernel is; compiled with -ffp-contract=off, the products and sums of each lane those
/// of the scalar route, so every target gives its bits.

#include <cstddef>
#include <cstdint>

#include "core/pose_kernel.hpp"

namespace pkmx::online_kernel {

/// The bounds a block's samples are checked against (StudyLimits, AxisLimits).
struct PoseLimits {
  double min_type1 = 0.0, min_type2 = 0.0, max_torque = 0.0, max_force = 0.0;
};

/// What reduce_poses gives of lanes j0 .. j0 + n - 1 of a block. The minima and maxima start
/// from +inf and -inf and compare as std::min and std::max do (a NaN never replaces a value);
/// the first lanes are offsets from j0, -1 where no lane meets the condition.
struct PosesReduction {
  double min_type1 = 0.0, min_type2 = 0.0;      ///< min of the margins
  double peak_motor[3] = {}, peak_force[3] = {};  ///< max |tau_i|, max |F_i|
  std::int32_t first_type1 = -1;   ///< type1 margin < min_type1
  std::int32_t first_type2 = -1;   ///< type2 margin < min_type2
  std::int32_t first_torque = -1;  ///< some |tau_i| > max_torque
  std::int32_t first_force = -1;   ///< some |F_i| > max_force
  std::uint64_t positive = 0;      ///< bit j - j0: det J_p > 0
  /// w_j power_j (OnlineReducer::pose: power = sum_i |tau_i thetadot_i| then, over the moving
  /// axes, + |F_i sdot_i|, from +0, in that order), at index j (the lane; others unset).
  alignas(64) double weighted_power[pose_kernel::kBlock] = {};
};

/// Lanes j0 .. j0 + n - 1 of a block (j0 + n <= the block's count), every one regular with both
/// margins above kSingularMargin. weight[j]: sample j's trapezoid weight; moving[i]: axis i
/// follows a path (its power term counts).
void reduce_poses(const pose_kernel::PoseSummary& ps, const pose_kernel::MovingSummary& ms,
                  const pose_kernel::AxisBlock& axes, const double* weight, const bool (&moving)[3], std::size_t j0,
                  std::size_t n, const PoseLimits& limits, PosesReduction& out);

/// The bounds on the moving axes.
struct AxisBounds {
  double half_stroke[3] = {};
  double max_speed = 0.0, max_acceleration = 0.0;
};

/// What reduce_axes gives of lanes 0 .. n - 1 of a block, per moving axis (the others keep the
/// start values: -inf for the maxima, -1 for the first lanes).
struct AxesReduction {
  double excess_max[3] = {}, speed_max[3] = {}, accel_max[3] = {};  ///< max |s_i| - stroke_i / 2, |sdot_i|, |sddot_i|
  std::int32_t first_stroke = -1;  ///< some moving axis with |s_i| - stroke_i / 2 > 1e-12
  std::int32_t first_speed = -1;   ///< some |sdot_i| > max_speed
  std::int32_t first_accel = -1;   ///< some |sddot_i| > max_acceleration
};

void reduce_axes(const pose_kernel::AxisBlock& axes, const bool (&moving)[3], std::size_t n, const AxisBounds& bounds,
                 AxesReduction& out);

}  // namespace pkmx::online_kernel
