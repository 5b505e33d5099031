#pragma once
/// @file problem.hpp
/// The optimisation layer's problem model (pkmx_optimise; no HDF5, no CLI, no CGAL here).
///
/// A problem maps a vector of continuous variables x (inside box bounds) to
///  - objectives in their natural sign (torques in N m, areas in m^2, margins); each objective says
///    whether it is minimised or maximised, the layer minimises sign * objective internally;
///  - a constraint violation v >= 0, with v == 0 exactly when x is feasible; larger is worse, so
///    infeasible points can be ranked (used to steer towards feasibility);
///  - a status code (problem-defined, e.g. DesignStatus for design problems; 0 = feasible);
///  - optional extra values per evaluation (stored beside the objectives in the trace).
/// evaluate() must be a pure function of x and callable from several threads at once: that is
/// what makes batch evaluation parallel and every result independent of the thread count.
///
/// Clients: the design problem (design_problem.hpp: offsets, link lengths, platform size), and
/// any other continuous search (e.g. online axis paths): derive from Problem, then run
/// optimise() (driver.hpp) on it.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace pkmx::opt {

/// What an evaluation says besides its objectives.
struct Outcome {
  double violation = 0.0;   ///< >= 0; 0 means feasible
  std::int32_t status = 0;  ///< problem-defined; 0 means feasible
};

/// Names, bounds and senses of a problem (fixed for its lifetime).
struct ProblemInfo {
  std::vector<std::string> variables;   ///< one name per variable
  std::vector<double> lower, upper;     ///< box bounds, lower[i] <= upper[i]
  std::vector<std::string> objectives;  ///< one name per objective
  std::vector<bool> maximise;           ///< per objective: true if larger is better
  std::vector<std::string> extras;      ///< names of the extra values per evaluation (may be empty)

  std::size_t dimension() const { return variables.size(); }
  std::size_t objective_count() const { return objectives.size(); }
  std::size_t extra_count() const { return extras.size(); }
};

class Problem {
 public:
  virtual ~Problem() = default;
  virtual const ProblemInfo& info() const = 0;
  /// Evaluates x (size dimension(), inside the bounds). Writes objective_count() objectives and
  /// extra_count() extras; objectives of an infeasible point may be NaN. Pure and thread-safe.
  virtual Outcome evaluate(std::span<const double> x, std::span<double> objectives,
                           std::span<double> extras) const = 0;
};

/// Every evaluation of a run, row by row (row-major arrays).
struct Trace {
  std::size_t dimension = 0, objectives = 0, extras = 0;
  std::vector<double> x;                  ///< rows x dimension
  std::vector<double> f;                  ///< rows x objectives, natural sign
  std::vector<double> extra;              ///< rows x extras
  std::vector<double> violation;          ///< rows
  std::vector<std::int32_t> status;       ///< rows
  std::vector<std::int32_t> generation;   ///< rows: 0 for the initial population
  std::vector<std::int32_t> restart;      ///< rows: restart index (global, see DriverSettings)

  explicit Trace(const ProblemInfo& info = {})
      : dimension(info.dimension()), objectives(info.objective_count()), extras(info.extra_count()) {}

  std::size_t size() const { return violation.size(); }
  bool feasible(std::size_t row) const { return violation[row] == 0.0; }
  std::span<const double> x_row(std::size_t row) const { return {x.data() + row * dimension, dimension}; }
  std::span<const double> f_row(std::size_t row) const { return {f.data() + row * objectives, objectives}; }
  std::span<const double> extra_row(std::size_t row) const { return {extra.data() + row * extras, extras}; }
  /// Adds n rows (zeroed); returns the first new row.
  std::size_t grow(std::size_t n);
  /// Appends another trace's rows.
  void append(const Trace& other);
  /// Rows [first, first + n) as a trace of the same shape.
  Trace slice(std::size_t first, std::size_t n) const;
};

/// Evaluates the rows [first, first + n) of `trace` from their x (already written there), in
/// parallel (oneTBB) when called with more than one row; each row is written only by its own
/// evaluation, so the result does not depend on the thread count. x is clipped into the bounds
/// first (and the clipped value kept).
void evaluate_rows(const Problem& problem, Trace& trace, std::size_t first, std::size_t n);

/// Evaluates points (row-major, n x dimension) into a new trace (generation 0, restart 0).
Trace evaluate_points(const Problem& problem, std::span<const double> points);

/// Feasibility-first penalty: the internal (minimised) value of objective j of a row:
///   feasible:   sign_j * f_j, sign_j = -1 for maximised objectives (NaN counts as infeasible);
///   infeasible: kInfeasiblePenalty + violation.
/// So every feasible point beats every infeasible one, and infeasible points are ranked by their
/// violation. Valid while |objective| < kInfeasiblePenalty (true of torques, areas and margins).
inline constexpr double kInfeasiblePenalty = 1.0e9;
double penalised(const ProblemInfo& info, const Trace& trace, std::size_t row, std::size_t objective);

/// Feasible in the penalty sense: violation 0 and every objective a number.
bool usable(const Trace& trace, std::size_t row);

/// True when row a is better than row b for a single objective: usable before unusable; among
/// usable the lower penalised objective 0; among unusable the lower violation. Ties: false.
bool better_row(const ProblemInfo& info, const Trace& trace, std::size_t a, std::size_t b);

/// True when row a Pareto-dominates row b (penalised objectives: no worse in all, better in one).
bool dominates(const ProblemInfo& info, const Trace& trace, std::size_t a, std::size_t b);

/// The non-dominated usable rows among `rows`, in ascending row order; rows with objective
/// vectors equal to an earlier one are left out (the earliest kept).
std::vector<std::size_t> non_dominated(const ProblemInfo& info, const Trace& trace, std::span<const std::size_t> rows);

/// The best row of a single-objective trace (better_row; ties keep the earliest); npos if empty.
std::size_t best_row(const ProblemInfo& info, const Trace& trace);

/// At most k best distinct usable rows, for seeding a start: single objective by better_row
/// (rows with equal x once); several objectives the non-dominated set, in row order.
std::vector<std::size_t> best_rows(const ProblemInfo& info, const Trace& trace, std::size_t k);

inline constexpr std::size_t npos = static_cast<std::size_t>(-1);

}  // namespace pkmx::opt
