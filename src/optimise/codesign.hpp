#pragma once
/// @file codesign.hpp
/// Online co-design: the dimensions (and the offsets the axes start from) chosen for the best
/// *online* cost. An evaluation of x (the design problem's variables: offsets, link lengths,
/// platform radius) is the design problem's offline evaluation at x (its feasibility and working
/// mode), then the online search of that design's axis paths: SLSQP with exact gradients from
/// its constant paths (optimise/online_nlp.hpp), judged by the ordinary evaluation. The
/// objective is the online cost so found; an x whose offline design is infeasible is infeasible.
/// Pure and thread-safe (each evaluation builds its own online problem), so an outer search
/// (the driver) evaluates its population on all cores.

#include <span>
#include <vector>

#include "optimise/design_problem.hpp"
#include "optimise/online_nlp.hpp"
#include "optimise/online_problem.hpp"
#include "optimise/problem.hpp"

namespace pkmx::opt {

class CoDesignProblem : public Problem {
 public:
  /// `design` is the offline problem (variables, bounds, the study), `settings` the online
  /// search's (knots, axis limits, costs: the first is minimised), `nlp` the inner SLSQP's.
  CoDesignProblem(const DesignProblem& design, const OnlineSettings& settings, const OnlineNlpSettings& nlp);

  const ProblemInfo& info() const override { return info_; }
  Outcome evaluate(std::span<const double> x, std::span<double> objectives, std::span<double> extras) const override;

  /// The inner search at x: its online problem's control values and cost (the design's mode
  /// and dimensions from x). False when the offline design at x is infeasible.
  bool solve(std::span<const double> x, std::vector<double>& control, double& cost, WorkingMode& mode) const;
  /// The online problem of the design at x in `mode`.
  OnlineProblem online(std::span<const double> x, WorkingMode mode) const;

  enum Extra : std::size_t { extra_offline_cost = 0, extra_mode, extra_slsqp_evaluations, extra_count };

 private:
  const DesignProblem* design_;
  OnlineSettings settings_;
  OnlineNlpSettings nlp_;
  ProblemInfo info_;
};

}  // namespace pkmx::opt
