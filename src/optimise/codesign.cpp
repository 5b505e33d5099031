#include "optimise/codesign.hpp"

#include <cmath>
#include <limits>

namespace pkmx::opt {

CoDesignProblem::CoDesignProblem(const DesignProblem& design, const OnlineSettings& settings, const OnlineNlpSettings& nlp)
    : design_(&design), settings_(settings), nlp_(nlp) {
  const ProblemInfo& d = design.info();
  info_.variables = d.variables;
  info_.lower = d.lower;
  info_.upper = d.upper;
  info_.objectives = {std::string("online_") + to_string(settings.costs.at(0))};
  info_.maximise = {false};
  info_.extras = {"offline_cost", "mode", "slsqp_evaluations"};
}

OnlineProblem CoDesignProblem::online(std::span<const double> x, WorkingMode mode) const {
  OnlineSettings s = settings_;
  s.costs.resize(1);
  return OnlineProblem(design_->design(x), mode, design_->trajectory(), design_->study().active, design_->study().limits, s);
}

bool CoDesignProblem::solve(std::span<const double> x, std::vector<double>& control, double& cost, WorkingMode& mode) const {
  const DesignMetrics m = design_->metrics(x);
  if (!m.feasible()) return false;
  mode = WorkingMode{static_cast<std::uint8_t>(m.mode)};
  const OnlineProblem p = online(x, mode);
  const OnlineNlpResult r = solve_online_nlp(p, p.start(), nlp_);
  control = r.x;
  cost = r.cost;
  return r.feasible;
}

Outcome CoDesignProblem::evaluate(std::span<const double> x, std::span<double> objectives, std::span<double> extras) const {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const DesignMetrics m = design_->metrics(x);
  objectives[0] = nan;
  if (!extras.empty()) {
    extras[extra_offline_cost] = nan;
    extras[extra_mode] = m.mode;
    extras[extra_slsqp_evaluations] = 0.0;
  }
  if (!m.feasible()) {
    return {design_violation(m, design_->study().limits, design_->trajectory().size()), static_cast<std::int32_t>(m.status)};
  }
  const OnlineProblem p = online(x, WorkingMode{static_cast<std::uint8_t>(m.mode)});
  const OnlineMetrics start = p.metrics(p.start());
  const OnlineNlpResult r = solve_online_nlp(p, p.start(), nlp_);
  if (!extras.empty()) {
    extras[extra_offline_cost] = cost_value(start, settings_.costs[0]);
    extras[extra_slsqp_evaluations] = r.evaluations;
  }
  if (!r.feasible) return {0.5, 20};
  objectives[0] = r.cost;
  return {0.0, 0};
}

}  // namespace pkmx::opt
