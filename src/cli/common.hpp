#pragma once
// Shared pieces of the pkmx subcommands: exit codes, error reporting, value parsing.
#include <array>
#include <optional>
#include <functional>
#include <stdexcept>
#include <string>

#include <CLI/CLI.hpp>

namespace pkmx::cli {

/// Exit codes, the same for every subcommand, documented in README.md and in --help.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;     ///< run-time or environment failure (I/O, disk full, output locked)
inline constexpr int kExitBadInput = 2;    ///< bad arguments, job file or input file (missing, not HDF5, damaged)
inline constexpr int kExitOutsideTolerance = 4;  ///< `simulate`: the platform left the tolerance
inline constexpr int kExitInterrupted = 130;
inline constexpr const char* kExitCodesHelp =
    "Exit codes: 0 success; 1 run-time or environment failure (I/O error, disk full, output held by\n"
    "another run); 2 bad input (arguments, job file, or an input file that is missing, not HDF5,\n"
    "truncated, damaged, not a pkmx file or another job's shard); 3 export refused as unsafe;\n"
    "4 simulate: the simulated platform left the tolerance; 130/143 stopped by SIGINT/SIGTERM.\n"
    "Errors are one line: pkmx: error: FILE: what.";

/// Bad command-line value: reported like a job error, exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The whole of `text` as a finite number, or nothing (empty, trailing characters, NaN, inf).
std::optional<double> parse_finite(const std::string& text);

/// Parses "A,B,C" into three finite numbers; throws UsageError naming the option.
std::array<double, 3> parse_triple(const std::string& option, const std::string& text);

/// "V" (the same for all three) or "V1,V2,V3", each > 0, or >= 0 when `inclusive`: one value per
/// motor or axis; throws UsageError naming the option.
std::array<double, 3> parse_one_or_three(const std::string& option, const std::string& text, bool inclusive);

/// A subcommand registers its options on `app` and returns the function that runs it.
using Runner = std::function<int()>;
Runner add_inspect(CLI::App& app);
Runner add_explore(CLI::App& app);
Runner add_summary(CLI::App& app);
Runner add_merge(CLI::App& app);
Runner add_workspace(CLI::App& app);
Runner add_export(CLI::App& app);
Runner add_optimise(CLI::App& app);
Runner add_simulate(CLI::App& app);

}  // namespace pkmx::cli
