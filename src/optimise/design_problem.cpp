#include "optimise/design_problem.hpp"

#include "engine/buildable.hpp"
#include "engine/online.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace pkmx::opt {

namespace {

double shortfall(double margin, double limit) {
  if (!(limit > 0.0) || std::isnan(margin)) return -1.0;
  return std::clamp((limit - margin) / limit, 0.0, std::nextafter(1.0, 0.0));
}

int column_of(const DesignExtension& ext, const char* name) {
  const auto& cols = ext.columns();
  for (std::size_t c = 0; c < cols.size(); ++c)
    if (cols[c].name == name) return static_cast<int>(c);
  throw std::invalid_argument(std::string("optimise: the design extension has no column '") + name + "'");
}

std::pair<double, double> grid_bounds(const Grid& g) {
  const auto [lo, hi] = std::minmax_element(g.begin(), g.end());
  return {*lo, *hi};
}

}  // namespace

double design_violation(const DesignMetrics& m, const StudyLimits& limits, std::size_t samples) {
  if (m.feasible()) return 0.0;
  const double unevaluated =
      samples == 0 || m.fail_sample < 0
          ? 0.5
          : std::clamp(static_cast<double>(samples - static_cast<std::size_t>(m.fail_sample)) / static_cast<double>(samples),
                       0.0, std::nextafter(1.0, 0.0));
  auto level = [&](double base, double u) { return base + (u >= 0.0 ? u : unevaluated); };
  switch (m.status) {
    case DesignStatus::feasible: return 0.0;
    case DesignStatus::unreachable: return level(4.0, -1.0);
    case DesignStatus::type1: return level(3.0, shortfall(m.min_type1_margin, limits.min_type1_margin));
    case DesignStatus::type2: return level(2.0, shortfall(m.min_type2_margin, limits.min_type2_margin));
    case DesignStatus::type2_crossed: return level(2.0, -1.0);
    case DesignStatus::torque_limit: {
      if (std::isnan(m.peak_torque) || !(limits.max_torque > 0.0)) return level(1.0, -1.0);
      const double r = std::max(0.0, (m.peak_torque - limits.max_torque) / limits.max_torque);
      return 1.0 + std::min(r / (1.0 + r), std::nextafter(1.0, 0.0));
    }
    // The buildable limits (engine/buildable.hpp): the whole trajectory is evaluated, so they
    // rank below the torque limit, in status order.
    case DesignStatus::interference:
    case DesignStatus::elbow_range:
    case DesignStatus::platform_joint_range:
    case DesignStatus::motor_speed:
    case DesignStatus::motor_acceleration:
    case DesignStatus::position_error:
    case DesignStatus::orientation_error:
    case DesignStatus::dexterity:
    case DesignStatus::footprint:
      return 0.5 + 0.05 * static_cast<double>(static_cast<int>(DesignStatus::footprint) - static_cast<int>(m.status)) + 0.025;
  }
  return 5.0;
}

DesignProblem::DesignProblem(const Job& job, int study, const std::vector<SampledTrajectory>& trajectories,
                             const DesignExtension* extension)
    : job_(&job), plan_(job, study), extension_(extension) {
  const StudySpec& s = plan_.spec();
  if (!s.optimise) throw std::invalid_argument("study '" + s.name + "' has no [study.optimise] table");
  const OptimiseSpec& o = *s.optimise;
  if (s.trajectories.size() != 1)
    throw std::invalid_argument("study '" + s.name + "': optimise takes a study with exactly one trajectory");
  trajectory_index_ = s.trajectories[0];
  trajectory_ = &trajectories.at(static_cast<std::size_t>(trajectory_index_));
  modes_ = s.modes;

  auto add = [&](const std::string& name, double lo, double hi) {
    info_.variables.push_back(name);
    info_.lower.push_back(lo);
    info_.upper.push_back(hi);
    return static_cast<int>(info_.variables.size() - 1);
  };
  auto swept = [&](const Grid& g) { return g.size() > 1; };
  if (o.offsets) {
    for (const int axis : s.active) {
      const auto [lo, hi] = grid_bounds(s.offsets[static_cast<std::size_t>(axis)]);
      add("offset_" + std::to_string(axis + 1), lo, hi);
      offset_axes_.push_back(axis);
    }
  }
  for (int i = 0; i < 3; ++i) {
    const bool variable = o.offsets && std::find(s.active.begin(), s.active.end(), i) != s.active.end();
    if (!variable && swept(s.offsets[static_cast<std::size_t>(i)]))
      throw std::invalid_argument("study '" + s.name + "': the grid sweeps offset " + std::to_string(i + 1) +
                                  " but it is not an optimisation variable");
  }
  auto lengths = [&](bool on, bool per_leg, const Bounds& b, const char* name, const std::array<Grid, 3>& grids,
                     int& first, int& count) {
    if (on) {
      count = per_leg ? 3 : 1;
      for (int i = 0; i < count; ++i)
        first = std::min(first < 0 ? 1 << 30 : first,
                         add(per_leg ? std::string(name) + "_" + std::to_string(i + 1) : std::string(name), b.min, b.max));
      return;
    }
    for (const Grid& g : grids)
      if (swept(g))
        throw std::invalid_argument("study '" + s.name + "': the grid sweeps " + name +
                                    " but it is not an optimisation variable");
  };
  lengths(o.crank_length, o.crank_per_leg, o.crank_bounds, "crank_length", s.crank_length, crank_first_, crank_count_);
  lengths(o.coupler_length, o.coupler_per_leg, o.coupler_bounds, "coupler_length", s.coupler_length, coupler_first_,
          coupler_count_);
  if (o.platform_radius) {
    radius_slot_ = add("platform_radius", o.platform_radius_bounds.min, o.platform_radius_bounds.max);
  } else if (s.platform_radius.size() > 1) {
    throw std::invalid_argument("study '" + s.name + "': the grid sweeps platform_radius but it is not an optimisation variable");
  }
  if (info_.variables.empty()) throw std::invalid_argument("study '" + s.name + "': optimise has no variables");

  for (const OptimiseObjective obj : o.objectives) {
    info_.objectives.push_back(to_string(obj));
    info_.maximise.push_back(maximised(obj));
    if (needs_workspace(obj)) workspace_ = true;
    if (obj == OptimiseObjective::energy || obj == OptimiseObjective::peak_force) wants_axes_ = true;
  }
  if (workspace_ && extension_) {
    area_column_ = column_of(*extension_, "workspace_area");
    free_area_column_ = column_of(*extension_, "singularity_free_area");
  }
  info_.extras = {"mode", "peak_torque", "rms_torque_1", "rms_torque_2", "rms_torque_3", "min_type1_margin",
                  "min_type2_margin", "fail_sample", "feasible_modes"};
  if (workspace_ && extension_)
    for (const ExtraColumn& c : extension_->columns()) info_.extras.push_back(c.name);
  if (s.buildable) {
    for (const char* name : {"min_clearance", "max_position_error", "footprint_area", "min_dexterity"}) {
      info_.extras.push_back(name);
    }
  }
}

DesignPoint DesignProblem::point(std::span<const double> x) const {
  DesignPoint p = plan_.decode(0);
  p.index = 0;
  p.trajectory = trajectory_index_;
  for (std::size_t v = 0; v < offset_axes_.size(); ++v) p.offset[static_cast<std::size_t>(offset_axes_[v])] = x[v];
  for (std::size_t i = 0; i < 3; ++i) {
    if (crank_count_) p.crank_length[i] = x[static_cast<std::size_t>(crank_first_) + (crank_count_ == 3 ? i : 0)];
    if (coupler_count_) p.coupler_length[i] = x[static_cast<std::size_t>(coupler_first_) + (coupler_count_ == 3 ? i : 0)];
  }
  if (radius_slot_ >= 0) p.platform_radius = x[static_cast<std::size_t>(radius_slot_)];
  return p;
}

Design DesignProblem::design(std::span<const double> x) const { return plan_.design(point(x)); }

DesignMetrics DesignProblem::metrics(std::span<const double> x) const {
  const Design d = design(x);
  DesignMetrics m = evaluate_design_direct(d, *trajectory_, modes_, study().limits);
  if (study().buildable) (void)apply_build_limits(d, *trajectory_, study(), m);
  return m;
}

Outcome DesignProblem::evaluate(std::span<const double> x, std::span<double> objectives, std::span<double> extras) const {
  if (workspace_ && !extension_) {
    std::string message = "study '";
    message += study().name;
    message += "': workspace objectives need the workspace extension";
    throw std::logic_error(message);
  }
  const Design d = design(x);
  const StudySpec& s = study();
  DesignMetrics m = evaluate_design_direct(d, *trajectory_, modes_, s.limits);
  const BuildMetrics b = s.buildable ? apply_build_limits(d, *trajectory_, s, m) : BuildMetrics{};
  std::array<double, 8> ws;
  ws.fill(DesignMetrics::nan());
  const bool with_workspace = workspace_ && m.feasible();
  const std::size_t n_ws = workspace_ ? extension_->columns().size() : 0;
  if (with_workspace) {
    if (n_ws > ws.size()) throw std::logic_error("design problem: too many extension columns");
    extension_->evaluate(d, *trajectory_, s, m, ws.data());
  }
  const double rms = std::max({m.rms_torque[0], m.rms_torque[1], m.rms_torque[2]});
  // Energy and linear-motor force with the axes at rest (the same evaluation as an online
  // study's constant paths), in the mode the evaluation kept.
  double energy = DesignMetrics::nan(), peak_force = DesignMetrics::nan();
  if (m.feasible() && wants_axes_) {
    const OnlineMetrics om = evaluate_online(d, *trajectory_, WorkingMode{static_cast<std::uint8_t>(m.mode)}, AxisPaths{},
                                             s.limits, AxisLimits{});
    energy = om.energy;
    peak_force = om.peak_force;
  }
  for (std::size_t j = 0; j < s.optimise->objectives.size(); ++j) {
    double v = DesignMetrics::nan();
    switch (s.optimise->objectives[j]) {
      case OptimiseObjective::peak_torque: v = m.peak_torque; break;
      case OptimiseObjective::rms_torque: v = rms; break;
      case OptimiseObjective::workspace_area: v = ws[static_cast<std::size_t>(area_column_)]; break;
      case OptimiseObjective::singularity_free_area: v = ws[static_cast<std::size_t>(free_area_column_)]; break;
      case OptimiseObjective::min_type1_margin: v = m.min_type1_margin; break;
      case OptimiseObjective::min_type2_margin: v = m.min_type2_margin; break;
      case OptimiseObjective::min_clearance: v = b.min_clearance; break;
      case OptimiseObjective::max_position_error: v = b.max_position_error; break;
      case OptimiseObjective::footprint_area: v = b.footprint_area; break;
      case OptimiseObjective::min_dexterity: v = b.min_dexterity; break;
      case OptimiseObjective::energy: v = energy; break;
      case OptimiseObjective::peak_force: v = peak_force; break;
      case OptimiseObjective::peak_axis_acceleration: v = m.feasible() ? 0.0 : DesignMetrics::nan(); break;
    }
    objectives[j] = v;
  }
  extras[extra_mode] = m.mode;
  extras[extra_peak_torque] = m.peak_torque;
  extras[extra_rms_torque_1] = m.rms_torque[0];
  extras[extra_rms_torque_2] = m.rms_torque[1];
  extras[extra_rms_torque_3] = m.rms_torque[2];
  extras[extra_min_type1_margin] = m.min_type1_margin;
  extras[extra_min_type2_margin] = m.min_type2_margin;
  extras[extra_fail_sample] = m.fail_sample;
  extras[extra_feasible_modes] = m.feasible_modes;
  for (std::size_t c = 0; c < n_ws; ++c) extras[extra_count_base + c] = ws[c];
  if (s.buildable) {
    const std::size_t e = extra_count_base + (workspace_ && extension_ ? extension_->columns().size() : 0);
    extras[e] = b.min_clearance;
    extras[e + 1] = b.max_position_error;
    extras[e + 2] = b.footprint_area;
    extras[e + 3] = b.min_dexterity;
  }
  return {design_violation(m, s.limits, trajectory_->size()), static_cast<std::int32_t>(m.status)};
}

std::vector<double> DesignProblem::grid_points(std::vector<std::uint64_t>* indices) const {
  std::vector<double> out;
  std::vector<double> x(info_.dimension());
  if (indices) indices->clear();
  for (std::uint64_t k = 0; k < plan_.count(); ++k) {
    const DesignPoint p = plan_.decode(k);
    for (std::size_t v = 0; v < offset_axes_.size(); ++v) x[v] = p.offset[static_cast<std::size_t>(offset_axes_[v])];
    for (int i = 0; i < crank_count_; ++i) x[static_cast<std::size_t>(crank_first_ + i)] = p.crank_length[static_cast<std::size_t>(i)];
    for (int i = 0; i < coupler_count_; ++i)
      x[static_cast<std::size_t>(coupler_first_ + i)] = p.coupler_length[static_cast<std::size_t>(i)];
    if (radius_slot_ >= 0) {
      // A study without a radius grid keeps the design's platform joints: its grid point is the
      // job's platform radius when it has one.
      double r = p.platform_radius;
      if (std::isnan(r) && job_->platform.radius) r = *job_->platform.radius;
      if (std::isnan(r)) continue;
      x[static_cast<std::size_t>(radius_slot_)] = r;
    }
    bool inside = true;
    for (std::size_t i = 0; i < x.size(); ++i) {
      const double tol = 1e-12 * std::max(1.0, std::abs(info_.upper[i]) + std::abs(info_.lower[i]));
      if (x[i] < info_.lower[i] - tol || x[i] > info_.upper[i] + tol) inside = false;
    }
    if (!inside) continue;
    out.insert(out.end(), x.begin(), x.end());
    if (indices) indices->push_back(k);
  }
  return out;
}

}  // namespace pkmx::opt
