#pragma once
/// @file optimise_output.hpp
/// The `pkmx optimise` output file (layout: docs/hdf5-layout.md, "Optimise outputs"): writer
/// (through an AtomicFile, OUT.h5.partial renamed on success) and reader (summary, export, merge).

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "engine/evaluate.hpp"
#include "engine/online.hpp"
#include "job/job.hpp"
#include "optimise/driver.hpp"

namespace pkmx {

inline constexpr const char* kOptimiseFormat = "pkmx-optimise";
inline constexpr std::int64_t kOptimiseFormatVersion = 1;

/// One design of an optimise result: the optimum, a front member or a grid start design.
struct OptimisedDesign {
  std::int64_t row = -1;  ///< trace row (-1 for a grid design)
  std::vector<double> x, objectives;
  std::array<double, 3> offsets{}, crank_length{}, coupler_length{};
  double platform_radius = 0.0;  ///< m; NaN when the study keeps the design's platform joints
  DesignMetrics metrics;
  TorqueSeries series;  ///< optimum only: per sample in the kept mode
};

/// The online stage of an online study (strategy = "online"; docs/hdf5-layout.md, `online/`):
/// the search over the axis paths' control values from the study's offline optimum.
struct OnlineStudyResult {
  int knots = 0;
  int degree = 5;
  double duration = 0.0;                 ///< s, the trajectory's T
  std::vector<std::int64_t> active;      ///< 1-based axis numbers, as in the job
  double max_axis_speed = 0.0, max_axis_acceleration = 0.0;
  double max_axis_force = 0.0;           ///< N; +inf when the job sets none
  double force_weight = 0.0;
  std::array<double, 3> carriage_mass{};
  std::vector<double> knot_vector;       ///< the clamped knot vector, s
  std::string start_reason;              ///< "" or why the online stage did not run
  double offline_max_torque = 0.0;       ///< N m, the offline optimum's peak |tau|; NaN when not run
  std::int32_t mode = -1;                ///< working-mode code kept (the offline optimum's); -1 when not run
  int first_restart = 0, restart_count = 0;
  std::string method = "cmaes";          ///< [study.online] method
  std::string objective = "peak_torque"; ///< the cost searched (its [study.optimise] name)
  /// What each stage of the search did, in order (global stage, then each SLSQP start and level).
  struct Stage {
    std::string kind;                    ///< "cmaes" or "nlp"
    std::int64_t knots = 0, start = 0;   ///< control values per axis; start index (-1: global)
    std::int64_t evaluations = 0;        ///< ordinary evaluations
    std::int64_t gradient_evaluations = 0;
    double cost = 0.0;                   ///< best feasible cost found (NaN: none)
  };
  std::vector<Stage> stages;
  std::vector<std::int64_t> front;       ///< two objectives: the trace's non-dominated usable rows
  /// [study.online] codesign: the outer search over the dimensions for the best online cost.
  struct CoDesign {
    opt::ProblemInfo info;
    opt::Trace trace;
    std::vector<opt::RestartSummary> restarts;
    std::vector<double> x;                   ///< the design chosen (the problem's variables)
    std::vector<double> control;             ///< its axis paths, 3 x knots
    std::int32_t mode = -1;
    double cost = 0.0;                       ///< its online cost, re-evaluated from control
    double baseline_cost = 0.0;              ///< the online search's with the offline optimum's dimensions
    bool improved = false;                   ///< cost < baseline_cost (else x is the offline optimum's)
  };
  std::optional<CoDesign> codesign;
  opt::ProblemInfo info;
  opt::Trace trace;
  std::vector<opt::RestartSummary> restarts;
  std::uint64_t feasible_count = 0;

  struct Optimum {
    std::vector<double> control;  ///< 3 x knots, m (inactive axes: their constant offset)
    OptimisedDesign design;       ///< x = the control values searched, offsets = s at t = 0
    std::vector<double> time;     ///< s, per sample
    OnlineSeries series;
    double peak_force = 0.0, peak_axis_speed = 0.0, peak_axis_acceleration = 0.0;
  };
  std::optional<Optimum> optimum;
  /// The offline optimum the search started from, evaluated with constant axes (when it ran).
  struct Offline {
    OptimisedDesign design;
    std::vector<Vec3> tau;
    double max_torque = 0.0;
  };
  std::optional<Offline> offline;

  /// N m: the online optimum's peak |tau|, NaN when none.
  double max_torque() const { return optimum ? optimum->design.metrics.peak_torque : DesignMetrics::nan(); }
};

/// What `pkmx optimise` found for one study.
struct OptimiseStudyResult {
  std::string name;
  int order = 0;              ///< index of the study in the job
  std::string trajectory;     ///< its trajectory's name
  OptimiseSpec spec;
  bool buildable = false;     ///< the study checks the buildable limits (statuses beyond torque_limit)
  int first_restart = 0, restart_count = 1;  ///< restarts in this file (a shard holds one)
  opt::ProblemInfo info;
  opt::Trace trace;
  std::vector<opt::RestartSummary> restarts;
  std::uint64_t feasible_count = 0;  ///< usable trace rows
  // The grid start (spec.grid_start): every grid point inside the bounds evaluated, the best seeded.
  std::uint64_t grid_count = 0, grid_feasible = 0;
  std::vector<OptimisedDesign> grid_best;  ///< the seeds, best first; grid_best[k].row = grid index
  std::optional<OptimisedDesign> optimum;  ///< single objective, when a usable point was found
  std::vector<OptimisedDesign> front;      ///< several objectives: the non-dominated set (trace row order)
  StudyStrategy strategy = StudyStrategy::offline;
  std::optional<OnlineStudyResult> online;  ///< strategy online: the online stage
};

struct OptimiseFile {
  std::string job_file, job_text, job_hash;
  std::string shard;  ///< "K/N" for a shard file, "" otherwise
  std::vector<OptimiseStudyResult> studies;
};

/// Writes `file` to out atomically. deflate_level 0..9.
void write_optimise_file(const std::filesystem::path& out, const OptimiseFile& file, int deflate_level = 4);
/// Reads a file written by write_optimise_file; throws h5::Error (or std::runtime_error for a
/// file of another format).
OptimiseFile read_optimise_file(const std::filesystem::path& path);
/// True when path is an HDF5 file whose root says format = "pkmx-optimise".
bool is_optimise_file(const std::filesystem::path& path);

}  // namespace pkmx
