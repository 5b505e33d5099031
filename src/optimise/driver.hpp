#pragma once
/// @file driver.hpp
/// Runs a pagmo2 algorithm (or NLopt's Nelder-Mead) on a Problem, recording every evaluation.
///
/// Determinism. A run is a set of independent restarts; restart k uses the seed
/// derive_seed(seed, k) for its random start and its algorithm, and never exchanges anything
/// with another restart. Inside a restart the algorithm runs one generation per evolve() call on
/// one thread; batches of evaluations (the initial population; offspring of the algorithms with
/// a batch evaluator: pso, nsga2) go through evaluate_rows(), which writes each result into its
/// own row. Restarts run in parallel and their traces are concatenated in restart order. So the
/// trace, the optimum and the front are the same for any thread count, and restarts k of N run
/// as separate processes (shards) and concatenated give the same trace as one process.
///
/// Infeasible points: the algorithms see the feasibility-first penalty of problem.hpp
/// (kInfeasiblePenalty + violation for every objective), so any feasible point beats any
/// infeasible one; the reported optimum and front contain usable (feasible) rows only.

#include <atomic>
#include <cstdint>
#include <functional>
#include <string_view>
#include <vector>

#include "job/job.hpp"
#include "optimise/problem.hpp"

namespace pkmx::opt {

struct Progress {
  int restart = 0;                 ///< global index
  int generation = 0;
  std::uint64_t evaluations = 0;   ///< over every restart of this run so far
  double best = 0.0;               ///< best penalised objective 0 so far (>= kInfeasiblePenalty: none feasible)
  double seconds = 0.0;            ///< wall time since this run (optimise() call) began, s
  /// What runs when it is not a generation of the global stage (e.g. the local stage: "SLSQP at
  /// 49 values per axis, start 1"); empty: restart and generation say it. Valid during the
  /// progress call only.
  std::string_view stage;
};

struct DriverSettings {
  OptimiseAlgorithm algorithm = OptimiseAlgorithm::cmaes;
  int population = 32;             ///< individuals per restart (nelder-mead: of its random start)
  int generations = 100;           ///< per restart (nelder-mead: budget = generations x population)
  std::uint64_t budget = 0;        ///< evaluations per restart, 0 = none; a generation that reaches it ends the restart
  std::uint64_t seed = 1;
  int first_restart = 0;           ///< global index of the first restart run here (a shard's)
  int restarts = 1;                ///< how many restarts, from first_restart on
  /// Single objective: a restart has converged, and stops, when its population's penalised
  /// objective range is <= ftol and its range in each variable <= xtol x (upper - lower).
  double ftol = 1e-9;
  double xtol = 1e-7;
  /// Individuals placed first in every restart's initial population (each dimension() values;
  /// clipped into the bounds), e.g. a grid's best designs; the rest are uniform random.
  std::vector<std::vector<double>> initial;
  /// Set from anywhere (a signal handler) to stop every restart after its current generation.
  const std::atomic<bool>* stop = nullptr;
  /// Called under a lock after each generation of each restart.
  std::function<void(const Progress&)> progress;
  /// Checkpointing (pkmx optimise --resume; storage/optimise_checkpoint.hpp). replay(restart,
  /// info): the rows an earlier run of that restart evaluated, in order, as a trace of the
  /// problem's shape (nullptr: none). Each is taken
  /// in place of evaluating its point when the point (clipped into the bounds) is that row's bit
  /// for bit; the first that differs ends the replay. Evaluations are deterministic, so the
  /// restart retraces its steps without their cost and ends where an uninterrupted run ends.
  std::function<const Trace*(int restart, const ProblemInfo& info)> replay;
  /// record(restart, trace, first, n): the restart's rows [first, first + n) not recorded (nor
  /// replayed) before, after its initial population and after each generation; called from the
  /// restart's thread (several restarts at once: it must be thread-safe).
  std::function<void(int restart, const Trace& trace, std::size_t first, std::size_t n)> record;
};

struct RestartSummary {
  int restart = 0;                 ///< global index
  std::uint64_t seed = 0;          ///< derive_seed(settings.seed, restart)
  std::uint64_t evaluations = 0;
  int generations = 0;             ///< generations run (after the initial population)
  bool converged = false;          ///< stopped by ftol/xtol
  std::size_t first_row = 0;       ///< its rows in the run's trace: [first_row, first_row + evaluations)
};

struct RunResult {
  Trace trace;
  std::vector<RestartSummary> restarts;
  std::size_t best = npos;          ///< single objective: best usable row; npos if none is usable
  std::vector<std::size_t> front;   ///< several objectives: non-dominated usable rows (row order)
  bool stopped = false;             ///< interrupted through settings.stop
};

/// Seed of restart k: SplitMix64 of (seed, k), reduced to 32 bits (pagmo's seed type).
std::uint64_t derive_seed(std::uint64_t seed, int restart);

/// Runs the restarts of `settings` on `problem` (threads: the caller's oneTBB arena). Throws
/// std::invalid_argument for settings the algorithm cannot take (e.g. population too small).
RunResult optimise(const Problem& problem, const DriverSettings& settings);

/// Best row / front of a trace made of several runs' traces (same rules as optimise()).
void select_results(const ProblemInfo& info, RunResult& result);

}  // namespace pkmx::opt
