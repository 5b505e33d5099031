#pragma once
/// @file online_problem.hpp
/// The online-redundancy problem: the linear axes move during the motion along axis paths
/// (core/axis_path.hpp, `knots` control values per active axis), the design (lengths, platform,
/// mode) is fixed, usually the study's best offline design. Variables: the control values of
/// the active axes' paths, each inside the axis stroke (so, by the B-spline's convex hull, the
/// path stays in the stroke at every instant). Objective: the peak rotary torque along the
/// motion, plus optionally force_weight x the peak linear-motor force (N m per N). Constraints:
/// the study's limits (reachability, margins, no Type II crossing, torque) and the axis limits
/// (speed, acceleration, force), every sample.
///
/// Constant paths at the design's offsets are the offline design (start()): they evaluate to its
/// offline torques exactly, so a search seeded with them is never worse than offline.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/axis_path.hpp"
#include "core/trajectory.hpp"
#include "engine/online.hpp"
#include "engine/online_gradient.hpp"
#include "job/job.hpp"
#include "optimise/problem.hpp"

namespace pkmx::opt {

/// What an online search minimises (the study's [study.optimise] objectives).
enum class OnlineCost : std::uint8_t {
  peak_torque,            ///< N m, max over motors and samples of |tau_i|
  rms_torque,             ///< N m, max over motors of the RMS of tau_i over the samples
  energy,                 ///< J, trapezoid integral of sum |tau_i thetadot_i| + sum |F_i sdot_i|
  peak_force,             ///< N, max over moving axes and samples of |F_i|
  peak_axis_acceleration, ///< m/s^2, max over moving axes and samples of |sddot_i|
};
const char* to_string(OnlineCost cost);
/// The cost of an ordinary evaluation (NaN where the metrics are undefined).
double cost_value(const OnlineMetrics& m, OnlineCost cost);

struct OnlineSettings {
  int knots = 6;             ///< control values per active axis
  AxisLimits axis_limits;    ///< speed, acceleration, force (infinite: none)
  double force_weight = 0.0; ///< objective = peak |tau| + force_weight * peak |F| (N m / N)
  /// The objectives, in order (one: a single optimum; two: a front). force_weight applies to a
  /// single peak_torque objective only.
  std::vector<OnlineCost> costs{OnlineCost::peak_torque};
  /// The study is buildable (StudySpec::buildable): every evaluation also measures the design
  /// along its moving axes (evaluate_build), the buildable limits make it infeasible (status
  /// interference .. footprint, as offline) and the four buildable extras are stored.
  bool buildable = false;
};

/// Violation of the axis limits (0 iff within them): for each violated limit r/(1 + r) with r
/// the relative excess, plus the stroke excess in units of the stroke.
double axis_violation(const OnlineMetrics& m, const AxisLimits& limits, double stroke);

class OnlineProblem : public Problem {
 public:
  /// `design` with its offsets as the starting (offline) positions, `mode` kept throughout,
  /// `active` the axes that move (0-based). Throws std::invalid_argument for no active axis,
  /// a bad knot count or an empty trajectory.
  OnlineProblem(const Design& design, WorkingMode mode, const SampledTrajectory& trajectory, std::vector<int> active,
                const StudyLimits& limits, const OnlineSettings& settings);

  const ProblemInfo& info() const override { return info_; }
  Outcome evaluate(std::span<const double> x, std::span<double> objectives, std::span<double> extras) const override;

  /// The offline design as a variable vector: every path constant at its axis offset.
  std::vector<double> start() const;
  /// Metrics of x (optionally with the per-sample series).
  OnlineMetrics metrics(std::span<const double> x, OnlineSeries* series = nullptr) const;
  /// What evaluate() writes for metrics m (objectives, extras; violation and status).
  Outcome describe(const OnlineMetrics& m, std::span<double> objectives, std::span<double> extras) const;
  /// The axis paths of x on the problem's table (spans into x).
  AxisPaths paths(std::span<const double> x) const;
  const AxisPathTable& table() const { return table_; }
  const StudyLimits& limits() const { return limits_; }
  /// The largest stroke of the moving axes (the unit of the stroke violation).
  double stroke() const;
  const AxisPathBasis& basis() const { return basis_; }
  const std::vector<int>& active() const { return active_; }
  const Design& design() const { return design_; }
  WorkingMode mode() const { return mode_; }
  const SampledTrajectory& trajectory() const { return *trajectory_; }
  const OnlineSettings& settings() const { return settings_; }
  /// The trajectory's platform-joint motions, the partials' inputs that do not depend on x.
  const SensitivityPath& sensitivity_path() const { return sensitivity_path_; }

  enum Extra : std::size_t {
    extra_peak_torque = 0, extra_peak_force, extra_peak_axis_speed, extra_peak_axis_acceleration,
    extra_min_type1_margin, extra_min_type2_margin, extra_design_status, extra_axis_status, extra_rms_torque,
    extra_energy, extra_count,
    // Buildable studies only, after the others.
    extra_min_clearance = extra_count, extra_max_position_error, extra_footprint_area, extra_min_dexterity
  };

 private:
  Design design_;
  WorkingMode mode_;
  const SampledTrajectory* trajectory_;
  std::vector<int> active_;
  StudyLimits limits_;
  OnlineSettings settings_;
  AxisPathBasis basis_;
  AxisPathTable table_;
  TrajectoryLanes trig_;  ///< the trajectory in SIMD lanes, once for every evaluation
  SensitivityPath sensitivity_path_;
  ProblemInfo info_;
};

}  // namespace pkmx::opt
