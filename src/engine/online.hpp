#pragma once
/// @file online.hpp
/// Online redundancy: a design evaluated along a trajectory while its linear axes follow axis
/// paths (core/axis_path.hpp). Per sample the axes' s, sdot, sddot come from the paths, the
/// pose is evaluated with the moving bases, and the samples reduce to the offline metrics (peak
/// torque, margins, status, by the offline reduction: engine/accumulator.hpp) plus the axis
/// quantities (peak |F|, |sdot|, |sddot|, stroke) and the energy. Two routes with the same bits:
/// evaluate_online, the poses in SIMD lanes (pose_kernel::evaluate_moving_poses), and the
/// reference evaluate_online_scalar (evaluate_pose_scalar with AxisMotion, one pose at a time).
/// No HDF5, no CLI; the sample loop allocates nothing.

#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "core/axis_path.hpp"
#include "core/buildable.hpp"
#include "core/model.hpp"
#include "core/trajectory.hpp"
#include "engine/metrics.hpp"
#include "job/job.hpp"

namespace pkmx {

/// Limits of the linear axes, checked at every sample (infinite: unchecked).
struct AxisLimits {
  double max_speed = std::numeric_limits<double>::infinity();         ///< m/s, |sdot_i|
  double max_acceleration = std::numeric_limits<double>::infinity();  ///< m/s^2, |sddot_i|
  double max_force = std::numeric_limits<double>::infinity();         ///< N, |F_i|
};

/// The first axis condition that fails, in this order of precedence.
enum class AxisStatus : std::uint8_t {
  ok = 0,
  stroke = 1,        ///< |s_i| > stroke_i / 2 at some sample
  speed = 2,         ///< |sdot_i| > max_speed
  acceleration = 3,  ///< |sddot_i| > max_acceleration
  force = 4,         ///< |F_i| > max_force
};
const char* to_string(AxisStatus status);
/// An online evaluation's one status code (opt::Outcome, the in-memory trace): its DesignStatus,
/// or, for a design feasible in every other respect, this plus its AxisStatus. Above every
/// DesignStatus (the buildable ones included); the files store the two apart (trace/status,
/// trace/axis_status).
inline constexpr std::int32_t kAxisStatusCode = 100;

/// What a design with moving axes reduces to along its trajectory.
struct OnlineMetrics {
  DesignMetrics design;  ///< as offline (status, peak torque, rms, margins), with moving bases
  AxisStatus axis_status = AxisStatus::ok;
  std::int32_t axis_fail_sample = -1;  ///< first sample where axis_status's condition holds
  /// N, max over axes and samples of |F_i|; NaN when some sample could not be evaluated.
  double peak_force = std::numeric_limits<double>::quiet_NaN();
  std::array<double, 3> peak_force_axis{DesignMetrics::nan(), DesignMetrics::nan(), DesignMetrics::nan()};
  double peak_axis_speed = 0.0;         ///< m/s, max |sdot_i| over every axis and sample
  double peak_axis_acceleration = 0.0;  ///< m/s^2, max |sddot_i|
  double stroke_excess = 0.0;           ///< m, max of |s_i| - stroke_i / 2 (0 when inside everywhere)
  /// J, the energy the motors exchange with the machine along the trajectory:
  /// sum_k w_k (sum_i |tau_i thetadot_i| + sum_{i moving} |F_i sdot_i|), w_k the trapezoid
  /// weights on traj.t (trapezoid_weight); thetadot the moving-base crank rates. NaN when some
  /// sample could not be evaluated, like peak_force.
  double energy = std::numeric_limits<double>::quiet_NaN();
  std::int32_t evaluated = 0;           ///< samples evaluated before the first unevaluable one
  /// The buildable measures along the moving axes (core/buildable.hpp), where the caller asks
  /// for them (opt::OnlineProblem of a buildable study); not evaluated otherwise.
  BuildMetrics build;

  bool feasible() const { return design.feasible() && axis_status == AxisStatus::ok; }
};

/// The axes' paths: for each axis its control values on the table's basis, or an empty span
/// for an axis that stays at its design offset.
struct AxisPaths {
  const AxisPathTable* table = nullptr;
  std::array<std::span<const double>, 3> values{};
};

/// Per-sample series (optional output; allocates).
struct OnlineSeries {
  std::vector<Vec3> s, s_dot, s_ddot, tau, force, theta, theta_dot;
  std::vector<double> type1_margin, type2_margin, det_Jp;
};

/// Trapezoid weight of sample k on the times t (s): (t_1 - t_0) / 2 for the first,
/// (t_{k+1} - t_{k-1}) / 2 inside, (t_n - t_{n-1}) / 2 for the last; 0 for a single sample.
double trapezoid_weight(std::span<const double> t, std::size_t k);

/// Evaluates `design` in `mode` along `traj` with the axes following `paths` (table samples ==
/// traj samples). Stops at the first sample that cannot be evaluated (unreachable, exactly
/// singular), like the offline evaluation. The poses go through the SIMD kernel in blocks (the
/// special cases of solve_leg through the scalar route): evaluate_online_scalar's bits. trig:
/// TrajectoryLanes(traj), for a caller that evaluates many paths along one trajectory, or
/// nullptr to gather the samples (and compute cos and sin of each) here.
OnlineMetrics evaluate_online(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                              const AxisPaths& paths, const StudyLimits& limits, const AxisLimits& axis_limits,
                              OnlineSeries* series = nullptr, const TrajectoryLanes* trig = nullptr);

/// The reference route of evaluate_online: every sample by evaluate_pose_scalar with the moving
/// bases (AxisMotion), reduced by the same code.
OnlineMetrics evaluate_online_scalar(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                                     const AxisPaths& paths, const StudyLimits& limits,
                                     const AxisLimits& axis_limits, OnlineSeries* series = nullptr);

}  // namespace pkmx
