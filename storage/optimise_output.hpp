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

/// What `pkmx optimise` found for one study.
struct OptimiseStudyResult {
  std::string name;
  int order = 0;              ///< index of the study in the job
  std::string trajectory;     ///< its trajectory's name
  OptimiseSpec spec;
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
