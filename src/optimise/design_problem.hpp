#pragma once
/// @file design_problem.hpp
/// The design problem of `pkmx optimise`: a study's machine with continuous variables among
/// the offsets of its active axes, the crank and coupler lengths (shared or per leg) and the
/// platform circumradius; objectives among OptimiseObjective. Constraints are the study's limits
/// along the whole trajectory (reachability, both margins, no Type II crossing, torque limit).
///
/// An evaluation is the engine's per-pose route (evaluate_design_direct: every candidate mode,
/// the best feasible kept as explore keeps it), about samples x modes x 0.2 us, allocation-free
/// in the sample loop; workspace objectives add the exact workspace through a DesignExtension
/// (pkmx_geometry lives outside this layer: the caller passes it in).

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/trajectory.hpp"
#include "engine/evaluate.hpp"
#include "engine/explore.hpp"
#include "engine/sweep.hpp"
#include "job/job.hpp"
#include "optimise/problem.hpp"

namespace pkmx::opt {

/// Constraint violation of a design's metrics (0 iff feasible), continuous enough to steer:
///   unreachable 4 + u, type1 3 + u, type2 / type2_crossed 2 + u, torque_limit 1 + u, u in [0, 1):
///   for the margins u = (limit - margin) / limit where the margin is known, for the torque limit
///   u = r / (1 + r) with r = (peak - limit) / limit, otherwise u = the unevaluated fraction of
///   the trajectory (samples from the failing one on).
double design_violation(const DesignMetrics& m, const StudyLimits& limits, std::size_t samples);

class DesignProblem : public Problem {
 public:
  /// The study `study` of `job` with its [study.optimise] table. `extension` gives the workspace
  /// objectives (columns "workspace_area", "singularity_free_area"); without it (null) design(),
  /// point() and metrics() still work but evaluate() throws std::logic_error when an objective
  /// needs it. Throws std::invalid_argument when the study cannot be optimised.
  DesignProblem(const Job& job, int study, const std::vector<SampledTrajectory>& trajectories,
                const DesignExtension* extension = nullptr);

  const ProblemInfo& info() const override { return info_; }
  Outcome evaluate(std::span<const double> x, std::span<double> objectives, std::span<double> extras) const override;

  const StudySpec& study() const { return plan_.spec(); }
  const OptimiseSpec& spec() const { return *study().optimise; }
  const SampledTrajectory& trajectory() const { return *trajectory_; }
  int trajectory_index() const { return trajectory_index_; }
  /// The design point of x (offsets, lengths, radius; offset_index left 0).
  DesignPoint point(std::span<const double> x) const;
  /// The machine at x: the study's StudyPlan::design of point(x).
  Design design(std::span<const double> x) const;
  /// Metrics of x, as evaluate() computes them.
  DesignMetrics metrics(std::span<const double> x) const;

  /// The study's grid points inside the variable bounds, as variable vectors (row-major), in
  /// grid index order; `indices` receives their grid indices.
  std::vector<double> grid_points(std::vector<std::uint64_t>* indices = nullptr) const;

  /// Extra values per evaluation (ProblemInfo::extras), in this order.
  enum Extra : std::size_t {
    extra_mode = 0, extra_peak_torque, extra_rms_torque_1, extra_rms_torque_2, extra_rms_torque_3,
    extra_min_type1_margin, extra_min_type2_margin, extra_fail_sample, extra_feasible_modes, extra_count_base
  };

 private:
  const Job* job_;
  StudyPlan plan_;
  const SampledTrajectory* trajectory_ = nullptr;
  int trajectory_index_ = 0;
  const DesignExtension* extension_ = nullptr;
  ProblemInfo info_;
  std::vector<int> offset_axes_;   // variable slot -> axis, for the offset variables
  int crank_first_ = -1, crank_count_ = 0, coupler_first_ = -1, coupler_count_ = 0, radius_slot_ = -1;
  bool workspace_ = false;         // some objective needs the extension
  bool wants_axes_ = false;        // some objective needs the energy or the linear-motor force
  int area_column_ = -1, free_area_column_ = -1;
  std::vector<WorkingMode> modes_;
};

}  // namespace pkmx::opt
