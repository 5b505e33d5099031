#pragma once
/// @file online.hpp
/// Online redundancy: a design evaluated along a trajectory while its linear axes follow axis
/// paths (core/axis_path.hpp). Per sample the axes' s, sdot, sddot come from the paths, the
/// pose is evaluated with the moving bases (evaluate_pose with AxisMotion), and the samples
/// reduce to the offline metrics (peak torque, margins, status) plus the axis quantities (peak
/// |F|, |sdot|, |sddot|, stroke). No HDF5, no CLI; the sample loop allocates nothing.

#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "core/axis_path.hpp"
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
  /// J: trapezoid integral over traj.t of sum_i |tau_i thetadot_i| + sum_{moving i} |F_i sdot_i|;
  /// NaN when some sample could not be evaluated.
  double energy = std::numeric_limits<double>::quiet_NaN();
  std::int32_t evaluated = 0;           ///< samples evaluated before the first unevaluable one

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
  std::vector<Vec3> s, s_dot, s_ddot, tau, force, theta;
  std::vector<double> type1_margin, type2_margin, det_Jp;
};

/// Evaluates `design` in `mode` along `traj` with the axes following `paths` (table samples ==
/// traj samples). Stops at the first sample that cannot be evaluated (unreachable, exactly
/// singular), like the offline evaluation.
OnlineMetrics evaluate_online(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                              const AxisPaths& paths, const StudyLimits& limits, const AxisLimits& axis_limits,
                              OnlineSeries* series = nullptr);

}  // namespace pkmx
