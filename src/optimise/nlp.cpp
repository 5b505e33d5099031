#include "optimise/nlp.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <nlopt.hpp>

namespace pkmx::opt {

namespace {

/// One evaluation shared by NLopt's objective and constraint callbacks (they come in pairs at
/// the same x).
struct Cache {
  const SmoothProblem* problem = nullptr;
  const NlpSettings* settings = nullptr;
  std::vector<double> x, c, grad, jac;
  double f = 0.0;
  bool ok = false, valid = false, with_gradients = false;
  int evaluations = 0;

  /// poll: a stop requested ends the solve here (inside NLopt's callbacks only).
  void at(const double* xp, bool gradients, bool poll = true) {
    const std::size_t n = problem->dimension();
    if (valid && (with_gradients || !gradients) && std::memcmp(x.data(), xp, n * sizeof(double)) == 0) return;
    if (poll && settings->stop && settings->stop()) throw nlopt::forced_stop();
    x.assign(xp, xp + n);
    ++evaluations;
    ok = problem->evaluate(x, f, c, gradients, grad, jac);
    if (!ok) {
      // Not evaluable: a point the line search must back away from.
      f = std::abs(f) * 2.0 + 1e6;
      std::fill(c.begin(), c.end(), 1.0);
      std::fill(grad.begin(), grad.end(), 0.0);
      std::fill(jac.begin(), jac.end(), 0.0);
    }
    valid = true;
    with_gradients = gradients;
  }
};

double objective(unsigned n, const double* x, double* grad, void* data) {
  Cache& cache = *static_cast<Cache*>(data);
  cache.at(x, grad != nullptr);
  if (grad) std::copy_n(cache.grad.data(), n, grad);
  return cache.f;
}

void constraints(unsigned m, double* result, unsigned n, const double* x, double* grad, void* data) {
  Cache& cache = *static_cast<Cache*>(data);
  cache.at(x, grad != nullptr);
  std::copy_n(cache.c.data(), m, result);
  if (grad) std::copy_n(cache.jac.data(), static_cast<std::size_t>(m) * n, grad);
}

const char* result_name(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stopval_reached";
    case nlopt::FTOL_REACHED: return "ftol_reached";
    case nlopt::XTOL_REACHED: return "xtol_reached";
    case nlopt::MAXEVAL_REACHED: return "maxeval_reached";
    case nlopt::MAXTIME_REACHED: return "maxtime_reached";
    case nlopt::FAILURE: return "failure";
    case nlopt::INVALID_ARGS: return "invalid_args";
    case nlopt::OUT_OF_MEMORY: return "out_of_memory";
    case nlopt::ROUNDOFF_LIMITED: return "roundoff_limited";
    case nlopt::FORCED_STOP: return "forced_stop";
    default: return "unknown";
  }
}

}  // namespace

NlpResult solve_nlp(const SmoothProblem& problem, std::span<const double> x0, const NlpSettings& settings) {
  const std::size_t n = problem.dimension(), m = problem.constraint_count();
  if (x0.size() != n) throw std::invalid_argument("nlp: start of the wrong dimension");
  const std::vector<double> lo = problem.lower(), hi = problem.upper();
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = std::clamp(x0[i], lo[i], hi[i]);
  Cache cache;
  cache.problem = &problem;
  cache.settings = &settings;
  cache.c.assign(m, 0.0);
  cache.grad.assign(n, 0.0);
  cache.jac.assign(m * n, 0.0);
  nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(n));
  opt.set_lower_bounds(lo);
  opt.set_upper_bounds(hi);
  opt.set_min_objective(objective, &cache);
  if (m > 0) opt.add_inequality_mconstraint(constraints, &cache, std::vector<double>(m, settings.constraint_tol));
  opt.set_xtol_rel(settings.xtol_rel);
  opt.set_ftol_rel(settings.ftol_rel);
  opt.set_maxeval(settings.max_evaluations);
  NlpResult out;
  double f = 0.0;
  nlopt::result r = nlopt::FAILURE;
  try {
    r = opt.optimize(x, f);
  } catch (const nlopt::forced_stop&) {
    r = nlopt::FORCED_STOP;
  } catch (const nlopt::roundoff_limited&) {
    r = nlopt::ROUNDOFF_LIMITED;
  } catch (const std::runtime_error&) {
    r = nlopt::FAILURE;  // NLopt's generic failure (e.g. a singular QP)
  }
  // The result's values, after the solve: a stop requested meanwhile does not interrupt these.
  out.last = cache.x.empty() ? x : cache.x;
  cache.at(out.last.data(), false, false);
  out.last_f = cache.f;
  for (const double v : cache.c) out.last_violation = std::max(out.last_violation, v);
  out.x = x;
  cache.at(x.data(), false, false);
  out.f = cache.f;
  for (const double v : cache.c) out.max_violation = std::max(out.max_violation, v);
  out.evaluations = cache.evaluations;
  out.result = static_cast<int>(r);
  out.message = result_name(r);
  return out;
}

}  // namespace pkmx::opt
