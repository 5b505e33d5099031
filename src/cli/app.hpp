#pragma once
// The subcommands' work as library functions (the pkmx_app library): the pkmx executable is a
// thin dispatcher over them, and the Python module (python/) calls the same functions.
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "job/job.hpp"

namespace pkmx::cli {

/// `pkmx explore` options, as on the command line.
struct ExploreCommand {
  std::string job;
  std::string out;
  int threads = 0;  ///< 0: all cores
  bool dry_run = false;
  bool quiet = false;
  std::uint64_t block = 4096;
  int deflate = 1;
  std::string shard;
  bool resume = false;
};

/// Runs `pkmx explore`; returns its exit code (0, or 128 + signal when interrupted, progress kept in
/// OUT.ckpt). Throws JobError or UsageError on bad input, std::exception on run-time failures.
/// Installs SIGINT/SIGTERM handlers for the run and restores the previous ones on return.
int run_explore(const ExploreCommand& command);

/// `pkmx summary --json`: one object per study in the job's order.
nlohmann::ordered_json summary_json(const std::filesystem::path& file);

// `pkmx optimise` (pkmx::app::run_optimise) and optimise merges: optimise_app.hpp.

/// The job's design with linear-axis offsets s (`pkmx inspect --offsets`); throws UsageError naming
/// `option` when |s_i| exceeds half the stroke.
Design design_with_offsets(const Job& job, const std::array<double, 3>& s, const std::string& option = "--offsets");

}  // namespace pkmx::cli
