#include "optimise/online_problem.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/buildable.hpp"
#include "optimise/design_problem.hpp"

namespace pkmx::opt {

namespace {

double relative_excess(double value, double limit) {
  if (!(value > limit)) return 0.0;
  const double r = limit > 0.0 ? (value - limit) / limit : value;
  return std::min(r / (1.0 + r), std::nextafter(1.0, 0.0));
}

}  // namespace

const char* to_string(OnlineCost cost) {
  switch (cost) {
    case OnlineCost::peak_torque: return "peak_torque";
    case OnlineCost::rms_torque: return "rms_torque";
    case OnlineCost::energy: return "energy";
    case OnlineCost::peak_force: return "peak_force";
    case OnlineCost::peak_axis_acceleration: return "peak_axis_acceleration";
  }
  return "unknown";
}

double cost_value(const OnlineMetrics& m, OnlineCost cost) {
  switch (cost) {
    case OnlineCost::peak_torque: return m.design.peak_torque;
    case OnlineCost::rms_torque: return std::max({m.design.rms_torque[0], m.design.rms_torque[1], m.design.rms_torque[2]});
    case OnlineCost::energy: return m.energy;
    case OnlineCost::peak_force: return m.peak_force;
    case OnlineCost::peak_axis_acceleration: return m.peak_axis_acceleration;
  }
  return DesignMetrics::nan();
}

double axis_violation(const OnlineMetrics& m, const AxisLimits& limits, double stroke) {
  double v = relative_excess(m.peak_axis_speed, limits.max_speed) +
             relative_excess(m.peak_axis_acceleration, limits.max_acceleration);
  if (!std::isnan(m.peak_force)) v += relative_excess(m.peak_force, limits.max_force);
  if (m.stroke_excess > 1e-12) v += 1.0 + m.stroke_excess / std::max(stroke, 1e-9);
  // A force limit that was exceeded before an unevaluable sample still counts.
  if (v == 0.0 && m.axis_status != AxisStatus::ok) v = 0.5;
  return v;
}

OnlineProblem::OnlineProblem(const Design& design, WorkingMode mode, const SampledTrajectory& trajectory,
                             std::vector<int> active, const StudyLimits& limits, const OnlineSettings& settings)
    : design_(design),
      mode_(mode),
      trajectory_(&trajectory),
      active_(std::move(active)),
      limits_(limits),
      settings_(settings),
      basis_(settings.knots, trajectory.duration() > 0.0 ? trajectory.duration() : 1.0) {
  if (active_.empty()) throw std::invalid_argument("online: expected at least one active axis");
  if (trajectory.size() < 2 || !(trajectory.duration() > 0.0))
    throw std::invalid_argument("online: expected a trajectory of positive duration");
  // The paths are judged at the samples only: with fewer on a knot interval than its
  // polynomial's coefficients the path is free between them (the command line names the key:
  // cli/optimise_app.cpp).
  if (const std::size_t on = fewest_samples_per_knot_span(settings.knots, trajectory.t); on < kMinSamplesPerKnotSpan)
    throw std::invalid_argument("online: expected at least " + std::to_string(kMinSamplesPerKnotSpan) +
                                " samples on every knot interval of " + std::to_string(settings.knots) +
                                " control values, got " + std::to_string(on) + " (" +
                                std::to_string(trajectory.size()) + " samples)");
  table_ = AxisPathTable(basis_, trajectory.t);
  trig_ = TrajectoryLanes(trajectory);
  sensitivity_path_ = SensitivityPath(design_, trajectory);
  for (const int a : active_) {
    const Leg& leg = design_.legs[static_cast<std::size_t>(a)];
    for (int j = 0; j < settings.knots; ++j) {
      info_.variables.push_back("s" + std::to_string(a + 1) + "_" + std::to_string(j));
      info_.lower.push_back(-0.5 * leg.stroke);
      info_.upper.push_back(0.5 * leg.stroke);
    }
  }
  if (settings_.costs.empty() || settings_.costs.size() > 2)
    throw std::invalid_argument("online: expected one or two objectives");
  const bool weighted = settings.force_weight > 0.0 && settings_.costs.size() == 1 && settings_.costs[0] == OnlineCost::peak_torque;
  for (const OnlineCost c : settings_.costs) {
    info_.objectives.push_back(weighted ? "peak_torque_plus_weighted_force" : to_string(c));
    info_.maximise.push_back(false);
  }
  info_.extras = {"peak_torque", "peak_force", "peak_axis_speed", "peak_axis_acceleration",
                  "min_type1_margin", "min_type2_margin", "design_status", "axis_status", "rms_torque", "energy"};
  if (settings_.buildable) {
    for (const char* name : {"min_clearance", "max_position_error", "footprint_area", "min_dexterity"})
      info_.extras.push_back(name);
  }
}

std::vector<double> OnlineProblem::start() const {
  std::vector<double> x;
  for (const int a : active_) x.insert(x.end(), static_cast<std::size_t>(settings_.knots), design_.legs[static_cast<std::size_t>(a)].offset);
  return x;
}

AxisPaths OnlineProblem::paths(std::span<const double> x) const {
  AxisPaths paths{&table_, {}};
  const std::size_t k = static_cast<std::size_t>(settings_.knots);
  for (std::size_t v = 0; v < active_.size(); ++v) paths.values[static_cast<std::size_t>(active_[v])] = x.subspan(v * k, k);
  return paths;
}

double OnlineProblem::stroke() const {
  double stroke = 0.0;
  for (const int a : active_) stroke = std::max(stroke, design_.legs[static_cast<std::size_t>(a)].stroke);
  return stroke;
}

OnlineMetrics OnlineProblem::metrics(std::span<const double> x, OnlineSeries* series) const {
  OnlineMetrics m = evaluate_online(design_, *trajectory_, mode_, paths(x), limits_, settings_.axis_limits, series, &trig_);
  if (settings_.buildable && m.design.feasible()) {
    // The buildable limits, after the others (as offline, engine/buildable.hpp): the measures
    // along the moving axes, and the first limit they break as the design's status.
    std::array<bool, 3> moving{};
    for (const int a : active_) moving[static_cast<std::size_t>(a)] = true;
    m.build = evaluate_build(design_, *trajectory_, mode_, moving, &table_, paths(x).values);
    std::int32_t fail_sample = -1;
    const DesignStatus status = build_status(m.build, limits_, fail_sample);
    if (status != DesignStatus::feasible) {
      m.design.status = status;
      m.design.fail_sample = fail_sample;
    }
  }
  return m;
}

Outcome OnlineProblem::evaluate(std::span<const double> x, std::span<double> objectives,
                                std::span<double> extras) const {
  return describe(metrics(x), objectives, extras);
}

Outcome OnlineProblem::describe(const OnlineMetrics& m, std::span<double> objectives, std::span<double> extras) const {
  const double dv = design_violation(m.design, limits_, trajectory_->size());
  const double av = axis_violation(m, settings_.axis_limits, stroke());
  for (std::size_t j = 0; j < settings_.costs.size(); ++j) objectives[j] = cost_value(m, settings_.costs[j]);
  if (settings_.force_weight > 0.0 && settings_.costs.size() == 1 && settings_.costs[0] == OnlineCost::peak_torque)
    objectives[0] = m.design.peak_torque + settings_.force_weight * m.peak_force;
  if (!extras.empty()) {
    extras[extra_peak_torque] = m.design.peak_torque;
    extras[extra_peak_force] = m.peak_force;
    extras[extra_peak_axis_speed] = m.peak_axis_speed;
    extras[extra_peak_axis_acceleration] = m.peak_axis_acceleration;
    extras[extra_min_type1_margin] = m.design.min_type1_margin;
    extras[extra_min_type2_margin] = m.design.min_type2_margin;
    extras[extra_design_status] = static_cast<double>(m.design.status);
    extras[extra_axis_status] = static_cast<double>(m.axis_status);
    extras[extra_rms_torque] = cost_value(m, OnlineCost::rms_torque);
    extras[extra_energy] = m.energy;
    if (settings_.buildable) {
      extras[extra_min_clearance] = m.build.min_clearance;
      extras[extra_max_position_error] = m.build.max_position_error;
      extras[extra_footprint_area] = m.build.footprint_area;
      extras[extra_min_dexterity] = m.build.min_dexterity;
    }
  }
  const std::int32_t status = m.design.status != DesignStatus::feasible
                                  ? static_cast<std::int32_t>(m.design.status)
                                  : (m.axis_status != AxisStatus::ok ? kAxisStatusCode + static_cast<std::int32_t>(m.axis_status) : 0);
  return {dv + av, status};
}

}  // namespace pkmx::opt
