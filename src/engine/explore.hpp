#pragma once
/// @file explore.hpp
/// The batch engine: every design point of every study, evaluated in parallel blocks (oneTBB
/// pipeline: serial block generator -> parallel evaluation -> serial, in-order sink), so memory
/// stays bounded whatever the grid size and the output is identical for any thread count.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "engine/evaluate.hpp"
#include "engine/sweep.hpp"
#include "job/job.hpp"

namespace pkmx {

/// A column of extra per-design metrics (see DesignExtension).
struct ExtraColumn {
  std::string name, units, description;
};

/// A contiguous run of design points of one study, with their metrics.
struct ResultBlock {
  int study = 0;
  bool restored = false;    ///< replayed from a checkpoint, not evaluated in this run
  std::uint64_t begin = 0;  ///< index of the first design point in the study
  std::vector<DesignPoint> points;
  std::vector<DesignMetrics> metrics;
  /// Extra metrics, row-major points.size() x extra_columns->size(), when the study has them.
  const std::vector<ExtraColumn>* extra_columns = nullptr;
  std::vector<double> extra;
};

/// Details stored for the best designs of a study (best first).
struct BestDesign {
  std::uint64_t index = 0;
  DesignPoint point;
  DesignMetrics metrics;
  TorqueSeries series;  ///< per sample of trajectory point.trajectory, kept mode (empty if not asked)
  /// Singularity fields on the output grid, [phi][iy][ix] (row-major), NaN where unreachable.
  std::vector<double> field_det_Jp, field_type1, field_type2;
  /// Workspace boundary at the trajectory's start orientation, 5 values per arc (cx, cy, r,
  /// start, end), when the study has extra metrics and the extension gives arcs.
  std::vector<double> arcs;
  double arcs_phi = 0.0;
};

/// Per-design metrics computed beside the engine's own (e.g. exact workspaces, which need CGAL
/// and so live outside pkmx_engine). evaluate() is called from worker threads concurrently.
class DesignExtension {
 public:
  virtual ~DesignExtension() = default;
  virtual const std::vector<ExtraColumn>& columns() const = 0;
  virtual bool enabled(const StudySpec& study) const = 0;
  /// Fills columns().size() values for one design point.
  virtual void evaluate(const Design& design, const SampledTrajectory& trajectory, const StudySpec& study,
                        const DesignMetrics& metrics, double* out) const = 0;
  /// Details stored for a best design (BestDesign::arcs).
  virtual void best_detail(const Design& design, const SampledTrajectory& trajectory, BestDesign& best) const = 0;
};

/// What a study ends with, besides its rows.
struct StudyEnd {
  std::vector<BestDesign> best;      ///< the best best_k feasible designs, best first
  std::vector<BestDesign> selected;  ///< the study's `details` indices in this run's range, in index order
  std::uint64_t feasible = 0;        ///< feasible rows in this run's range
};

/// Receives results in index order from one thread at a time: a study's blocks in index order,
/// studies in order. end_study(s) comes once per study, in study order, after its blocks and
/// possibly after blocks of study s + 1 (explore computes a study's details while the next
/// study runs).
class ResultSink {
 public:
  virtual ~ResultSink() = default;
  virtual void begin(const Job& job, const std::vector<StudyPlan>& plans,
                     const std::vector<SampledTrajectory>& trajectories) = 0;
  virtual void write(const ResultBlock& block) = 0;
  virtual void end_study(const StudyPlan& plan, const StudyEnd& end) = 0;
  virtual void finish() = 0;
};

struct ExploreOptions {
  std::uint64_t block_size = 4096;  ///< design points per block (and HDF5 chunk rows)
  /// Called from the sink's thread after each block: (designs done, designs in total).
  std::function<void(std::uint64_t, std::uint64_t)> progress;
  /// Set to true from anywhere (a signal handler) to stop after the blocks in flight.
  const std::atomic<bool>* stop = nullptr;
  /// Per study, the index range to evaluate (a shard); empty: every design point.
  std::vector<IndexRange> ranges;
  /// Resume: yields, in index order, the blocks of study S already done in an earlier run
  /// (metrics filled, points may be left empty: they are decoded here); false when none is left
  /// for that study. Restored blocks must start at the study range's beginning and be aligned to
  /// block_size like the engine's own.
  std::function<bool(int study, ResultBlock& block)> restore;
  /// Extra per-design metrics for the studies that ask for them (may be null).
  const DesignExtension* extension = nullptr;
};

struct ExploreStats {
  std::uint64_t designs = 0;       ///< design points evaluated
  std::uint64_t mode_samples = 0;  ///< design points x modes x samples (pose evaluations)
  double seconds = 0.0;
  bool stopped = false;
};

/// The index range of each study for shard k (0-based) of n.
std::vector<IndexRange> shard_ranges(const Job& job, std::uint64_t k, std::uint64_t n);

/// Runs every study of the job. Thread count: the caller's oneTBB arena / global_control.
ExploreStats explore(const Job& job, ResultSink& sink, const ExploreOptions& options = {});

/// Samples every trajectory of the job (in job order).
std::vector<SampledTrajectory> sample_trajectories(const Job& job);

/// Grid coordinates of the singularity fields: res points from -w to w.
std::vector<double> field_axis(const OutputSpec& out);

}  // namespace pkmx
