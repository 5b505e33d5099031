#pragma once
/// @file optimise_app.hpp
/// `pkmx optimise` and the optimise side of `pkmx merge` as library functions (in pkmx_app),
/// so the command line and the Python module run exactly the same code.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "optimise/driver.hpp"
#include "storage/optimise_output.hpp"

namespace pkmx::app {

/// Bad command-line style input (exit code 2), as opposed to a run-time failure.
class OptimiseUsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct OptimiseRunOptions {
  std::filesystem::path job;
  /// Output file; with a shard, the folder that receives optimise-K-of-N.h5.
  std::filesystem::path out;
  int threads = 0;                     ///< 0: all cores; results do not depend on it
  std::optional<std::uint64_t> seed;   ///< overrides every study's seed
  std::string study;                   ///< only this study ("" = every study with [study.optimise])
  int shard_k = 0, shard_n = 0;        ///< 1-based shard K of N (0: no shard); runs restart K-1 of N
  bool quiet = false;                  ///< no closing lines on stderr
  /// Continue from OUT.ckpt (storage/optimise_checkpoint.hpp), the log every run keeps while it
  /// runs: the searches retrace the logged evaluations without their cost and the file is the
  /// one an uninterrupted run writes. With a complete OUT: nothing to do.
  bool resume = false;
  const std::atomic<bool>* stop = nullptr;  ///< set to stop after the current generations (nothing written)
  /// Called under a lock after each generation: (study name, progress).
  std::function<void(const std::string&, const opt::Progress&)> progress;
};

struct OptimiseRunReport {
  std::filesystem::path written;  ///< the file written (empty when stopped)
  bool stopped = false;
  bool already_complete = false;  ///< --resume found the output complete: nothing was run
  std::filesystem::path checkpoint;  ///< the log kept when stopped (for --resume)
  std::uint64_t replayed = 0;     ///< rows of the log a --resume run could replay
  std::uint64_t evaluations = 0;       ///< optimiser evaluations (trace rows), every study
  std::uint64_t grid_evaluations = 0;  ///< grid-start evaluations, every study
  std::uint64_t online_evaluations = 0;  ///< online-stage evaluations (axis paths), every online study
  double seconds = 0.0;                ///< wall time of grid starts and optimisation
  /// One line per study: grid best vs optimum, and for an online study a second line: offline
  /// optimum vs online optimum (what the CLI prints).
  std::vector<std::string> lines;
};

/// Runs `pkmx optimise`. Throws JobError (bad job), OptimiseUsageError (bad options) or
/// std::runtime_error / h5::Error (run-time failure).
OptimiseRunReport run_optimise(const OptimiseRunOptions& options);

/// Merges optimise shard files (optimise-K-of-N.h5 of one job, every K once) into out: per study
/// the traces in restart order, then the best optimum or the merged non-dominated set, exactly
/// as one process running the same N restarts. Throws OptimiseUsageError for missing,
/// duplicated or foreign shards.
void merge_optimise(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out);

/// One line per study, for the CLI and scripts/run: grid best beside the optimum.
std::string describe_result(const OptimiseStudyResult& s);

}  // namespace pkmx::app
