#pragma once
// Shared pieces of the pkmx subcommands: exit codes, error reporting, value parsing.
#include <array>
#include <functional>
#include <stdexcept>
#include <string>

#include <CLI/CLI.hpp>

namespace pkmx::cli {

/// Exit codes, documented in README.md.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;     ///< I/O or internal error
inline constexpr int kExitBadInput = 2;    ///< bad job file or command line
inline constexpr int kExitInterrupted = 130;

/// Bad command-line value: reported like a job error, exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Parses "A,B,C" into three finite numbers; throws UsageError naming the option.
std::array<double, 3> parse_triple(const std::string& option, const std::string& text);

/// A subcommand registers its options on `app` and returns the function that runs it.
using Runner = std::function<int()>;
Runner add_inspect(CLI::App& app);
Runner add_explore(CLI::App& app);
Runner add_summary(CLI::App& app);
Runner add_merge(CLI::App& app);
Runner add_workspace(CLI::App& app);
Runner add_export(CLI::App& app);
Runner add_optimise(CLI::App& app);

}  // namespace pkmx::cli
