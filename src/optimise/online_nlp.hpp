#pragma once
/// @file online_nlp.hpp
/// The local stage of an online search: the axis paths' control values optimised by SLSQP
/// (nlp.hpp) with exact gradients (engine/online_gradient.hpp), in epigraph form.
///
/// For a peak cost (peak_torque, peak_force, peak_axis_acceleration) the variables are the
/// control values c and t, and the program is
///   minimise t  subject to  -t <= q(t_k) <= t  at every sample k and for every motor/axis,
/// for rms_torque  rms_i(c) <= t  (three rows), and for energy the integral itself is the
/// objective (no t). The study's limits are rows at every sample: |sdot_i|, |sddot_i| (linear in
/// c), |F_i|, |tau_i| <= max_torque, the Type I margin (each leg's sin(alpha - theta), of its
/// sign at the start, >= min_type1_margin) and the Type II margin (det N / prod |N_i| likewise);
/// the stroke holds through the bounds (the B-spline's convex hull). An optional second cost
/// bounded by a value (cost <= epsilon) makes the epsilon-constraint program of a front.
///
/// Screening: rows far from active (value below -screen in their normalised units) are left out
/// of a round; after each round every row is checked at the result and those near active added,
/// until none is violated (at most `rounds` rounds).
///
/// Feasibility and the reported cost are never the NLP's: every point SLSQP evaluates is also
/// evaluated by the ordinary evaluation (OnlineProblem::metrics), and the result is the best
/// point feasible there, or the start when none is better, so the stage never returns a point
/// worse than its start.

#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "optimise/nlp.hpp"
#include "optimise/online_problem.hpp"
#include "optimise/problem.hpp"

namespace pkmx::opt {

struct OnlineNlpSettings {
  NlpSettings nlp;
  int rounds = 12;       ///< screening rounds
  double screen = 0.5;   ///< rows with a value >= -screen (normalised) take part in a round
  double round_gain = 1e-3;  ///< two rounds in a row gaining less (relative) end the solve
  double trust = 0.2;    ///< largest trust region per round, as a fraction of each bound width
  /// A round's rows: those whose linearisation can reach active within the trust region, its
  /// reach widened by this fraction (OnlineProgram::focus; > -1); none: every screened row.
  std::optional<double> focus_slack = 0.25;
  /// Objective index into the problem's costs (the cost minimised).
  std::size_t objective = 0;
  /// Epsilon constraint: cost bound.first <= bound.second.
  std::optional<std::pair<OnlineCost, double>> bound;
  /// Called after each ordinary evaluation with the best feasible cost so far (infinity: none),
  /// from the solving thread (progress reports; nothing in the result depends on it).
  std::function<void(double best)> progress;
};

struct OnlineNlpResult {
  std::vector<double> x;     ///< the best point feasible by the ordinary evaluation (the start if none better)
  double cost = 0.0;         ///< its ordinary cost (the one minimised)
  bool feasible = false;     ///< x is feasible (and, with a bound, within it)
  bool improved = false;     ///< x is strictly better than the start
  int evaluations = 0;       ///< SLSQP evaluations (each with exact gradients), all rounds
  int value_evaluations = 0; ///< ordinary evaluations (the start and every point SLSQP visited)
  int rounds = 0;
  std::string message;       ///< SLSQP's last result
};

/// Runs the local stage from x0 (the problem's variables). Every ordinary evaluation is appended
/// to `trace` when given (generation: SLSQP evaluation number, restart: `restart`).
OnlineNlpResult solve_online_nlp(const OnlineProblem& problem, std::span<const double> x0,
                                 const OnlineNlpSettings& settings, Trace* trace = nullptr, int restart = 0);

/// The gradient of the cost's value function at x, by the same partials (for tests and
/// benchmarks): d cost / d c for energy and rms_torque; for the peak costs the gradient of the
/// sample and motor where the peak is. False where x cannot be evaluated.
bool online_cost_gradient(const OnlineProblem& problem, OnlineCost cost, std::span<const double> x, double& value,
                          std::span<double> gradient);

/// A Jacobian with respect to the control values whose row r touches, on each active axis v,
/// only the kBand values under its sample's support: columns v knots + first[r] + j, j < kBand
/// (entries past the axis's last value are zero).
struct BandedJacobian {
  static constexpr std::size_t kBand = kAxisPathDegree + 1;
  std::size_t rows = 0, columns = 0, axes = 0, knots = 0;
  std::vector<int> first;      ///< per row
  std::vector<double> values;  ///< row r, axis v, entry j at (r axes + v) kBand + j
  double operator()(std::size_t r, std::size_t c) const;
  std::vector<double> dense() const;  ///< rows x columns, row-major
};

/// tau at every sample (3 rows per sample: tau[3 k + i]) and its Jacobian with respect to x.
bool online_torque_jacobian(const OnlineProblem& problem, std::span<const double> x, std::vector<double>& tau,
                            BandedJacobian& jacobian);

}  // namespace pkmx::opt
