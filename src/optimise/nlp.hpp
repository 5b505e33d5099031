#pragma once
/// @file nlp.hpp
/// The local, gradient-based stage of the optimisation layer: a smooth nonlinear program
///   minimise f(x) subject to c(x) <= 0 (m rows), lower <= x <= upper,
/// with exact first derivatives, solved by NLopt's SLSQP (sequential quadratic programming with
/// a BFGS Hessian, dense; D. Kraft 1988). Any problem that provides gradients derives from
/// SmoothProblem. SLSQP, not IPOPT: the problems here have tens to about two hundred variables
/// and a few thousand constraint rows after screening (see online_nlp.hpp), where a dense QP
/// is cheap; NLopt is already a dependency and its SLSQP honours the bounds at every iterate.

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

namespace pkmx::opt {

class SmoothProblem {
 public:
  virtual ~SmoothProblem() = default;
  virtual std::size_t dimension() const = 0;
  virtual std::size_t constraint_count() const = 0;
  virtual std::vector<double> lower() const = 0;
  virtual std::vector<double> upper() const = 0;
  /// f and c (constraint_count() rows) at x, and when `gradients` their derivatives: grad
  /// (dimension()) and jac (row-major, constraint_count() x dimension()). False when x cannot be
  /// evaluated (the solver then backs off). Called from one thread.
  virtual bool evaluate(std::span<const double> x, double& f, std::span<double> c, bool gradients,
                        std::span<double> grad, std::span<double> jac) const = 0;
};

struct NlpSettings {
  int max_evaluations = 200;     ///< SLSQP evaluations (each with gradients)
  double xtol_rel = 1e-8;
  double ftol_rel = 1e-10;
  double constraint_tol = 1e-9;  ///< per row, in the row's (normalised) units
  std::function<bool()> stop;    ///< polled per evaluation; true ends the solve (forced stop)
};

struct NlpResult {
  std::vector<double> x;       ///< SLSQP's result (its best feasible point, else its start)
  std::vector<double> last;    ///< the last point evaluated (may be infeasible)
  double last_f = 0.0, last_violation = 0.0;  ///< f and max(0, c) at last
  double f = 0.0;
  double max_violation = 0.0;  ///< max(0, c) at x
  int evaluations = 0;
  int result = 0;              ///< nlopt::result code (negative: failure, e.g. roundoff)
  std::string message;         ///< its name
};

/// Runs SLSQP from x0 (clipped into the bounds).
NlpResult solve_nlp(const SmoothProblem& problem, std::span<const double> x0, const NlpSettings& settings);

}  // namespace pkmx::opt
