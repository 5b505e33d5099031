#include "engine/online.hpp"

#include <algorithm>
#include <cmath>

#include "core/evaluate.hpp"

namespace pkmx {

const char* to_string(AxisStatus status) {
  switch (status) {
    case AxisStatus::ok: return "ok";
    case AxisStatus::stroke: return "axis_stroke";
    case AxisStatus::speed: return "axis_speed";
    case AxisStatus::acceleration: return "axis_acceleration";
    case AxisStatus::force: return "axis_force";
  }
  return "unknown";
}

namespace {

/// First sample per condition (DesignStatus and AxisStatus), -1 when it never holds.
struct FirstSamples {
  std::array<std::int32_t, kDesignStatusCount> design;
  std::array<std::int32_t, 5> axis;
  FirstSamples() {
    design.fill(-1);
    axis.fill(-1);
  }
  void flag(DesignStatus s, std::int32_t k) {
    auto& f = design[static_cast<std::size_t>(s)];
    if (f < 0) f = k;
  }
  void flag(AxisStatus s, std::int32_t k) {
    auto& f = axis[static_cast<std::size_t>(s)];
    if (f < 0) f = k;
  }
};

}  // namespace

OnlineMetrics evaluate_online(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                              const AxisPaths& paths, const StudyLimits& limits, const AxisLimits& axis_limits,
                              OnlineSeries* series) {
  OnlineMetrics out;
  DesignMetrics& m = out.design;
  m.mode = mode.bits;
  if (series) *series = OnlineSeries{};
  FirstSamples first;
  Design d = design;  // offsets change per sample: a local copy (fixed-size, no heap)
  std::array<double, 3> peak_motor{0.0, 0.0, 0.0}, sum_sq{0.0, 0.0, 0.0}, peak_force{0.0, 0.0, 0.0};
  double peak = -1.0, min_type1 = DesignMetrics::nan(), min_type2 = 1.0;
  bool last_positive = false, undefined = false;
  double energy = 0.0;
  std::int32_t count = 0;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const auto ks = static_cast<std::int32_t>(k);
    AxisMotion axes;
    for (std::size_t i = 0; i < 3; ++i) {
      Leg& leg = d.legs[i];
      if (paths.values[i].empty()) {
        leg.offset = design.legs[i].offset;
        continue;
      }
      const AxisState a = paths.table->at(k, paths.values[i]);
      leg.offset = a.s;
      axes.s_dot(static_cast<int>(i)) = a.s_dot;
      axes.s_ddot(static_cast<int>(i)) = a.s_ddot;
      const double excess = std::abs(a.s) - 0.5 * leg.stroke;
      if (excess > out.stroke_excess) out.stroke_excess = excess;
      if (excess > 1e-12) first.flag(AxisStatus::stroke, ks);
      const double speed = std::abs(a.s_dot), accel = std::abs(a.s_ddot);
      out.peak_axis_speed = std::max(out.peak_axis_speed, speed);
      out.peak_axis_acceleration = std::max(out.peak_axis_acceleration, accel);
      if (speed > axis_limits.max_speed) first.flag(AxisStatus::speed, ks);
      if (accel > axis_limits.max_acceleration) first.flag(AxisStatus::acceleration, ks);
    }
    const PoseEvaluation ev = evaluate_pose(d, traj.p[k], traj.pdot[k], traj.pddot[k], mode, false, &axes);
    if (ev.status == PoseStatus::unreachable) {
      first.flag(DesignStatus::unreachable, ks);
      undefined = true;
      break;
    }
    min_type1 = std::isnan(min_type1) ? ev.jac.type1_margin : std::min(min_type1, ev.jac.type1_margin);
    if (ev.jac.type1_margin < limits.min_type1_margin) first.flag(DesignStatus::type1, ks);
    if (ev.status == PoseStatus::type1_singular) {
      first.flag(DesignStatus::type1, ks);
      undefined = true;
      break;
    }
    if (ev.status == PoseStatus::type2_singular) {
      first.flag(DesignStatus::type2, ks);
      undefined = true;
      break;
    }
    min_type2 = std::min(min_type2, ev.jac.type2_margin);
    if (ev.jac.type2_margin < limits.min_type2_margin) first.flag(DesignStatus::type2, ks);
    const bool positive = ev.jac.det_Jp > 0.0;
    if (k > 0 && positive != last_positive) first.flag(DesignStatus::type2_crossed, ks);
    last_positive = positive;
    for (int i = 0; i < 3; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      const double a = std::abs(ev.tau(i));
      sum_sq[ui] += ev.tau(i) * ev.tau(i);
      peak_motor[ui] = std::max(peak_motor[ui], a);
      if (a > peak) {
        peak = a;
        m.peak_sample = ks;
        m.peak_motor = static_cast<std::int8_t>(i);
      }
      if (a > limits.max_torque) first.flag(DesignStatus::torque_limit, ks);
      const double f = std::abs(ev.force(i));
      peak_force[ui] = std::max(peak_force[ui], f);
      if (f > axis_limits.max_force) first.flag(AxisStatus::force, ks);
    }
    {
      // Trapezoid weight of sample k on traj.t.
      const std::size_t n = traj.size();
      const double lo = traj.t[k > 0 ? k - 1 : k], hi = traj.t[k + 1 < n ? k + 1 : k];
      double power = 0.0;
      for (int i = 0; i < 3; ++i) {
        power += std::abs(ev.tau(i) * ev.rates.theta_dot(i));
        if (!paths.values[static_cast<std::size_t>(i)].empty()) power += std::abs(ev.force(i) * axes.s_dot(i));
      }
      energy += 0.5 * (hi - lo) * power;
    }
    ++count;
    if (series) {
      series->s.emplace_back(d.legs[0].offset, d.legs[1].offset, d.legs[2].offset);
      series->s_dot.push_back(axes.s_dot);
      series->s_ddot.push_back(axes.s_ddot);
      series->tau.push_back(ev.tau);
      series->force.push_back(ev.force);
      series->theta.push_back(ev.ik.theta());
      series->type1_margin.push_back(ev.jac.type1_margin);
      series->type2_margin.push_back(ev.jac.type2_margin);
      series->det_Jp.push_back(ev.jac.det_Jp);
    }
  }
  out.evaluated = count;
  m.min_type1_margin = min_type1;
  if (!undefined && count > 0) {
    m.peak_torque = peak;
    for (std::size_t i = 0; i < 3; ++i) {
      m.peak_torque_motor[i] = peak_motor[i];
      m.rms_torque[i] = std::sqrt(sum_sq[i] / static_cast<double>(count));
      out.peak_force_axis[i] = peak_force[i];
    }
    out.peak_force = std::max({peak_force[0], peak_force[1], peak_force[2]});
    out.energy = energy;
    m.min_type2_margin = min_type2;
  } else {
    m.peak_sample = -1;
    m.peak_motor = -1;
  }
  m.status = DesignStatus::feasible;
  m.fail_sample = -1;
  for (int s = 1; s < kDesignStatusCount; ++s) {
    if (first.design[static_cast<std::size_t>(s)] >= 0) {
      m.status = static_cast<DesignStatus>(s);
      m.fail_sample = first.design[static_cast<std::size_t>(s)];
      break;
    }
  }
  for (int s = 1; s < 5; ++s) {
    if (first.axis[static_cast<std::size_t>(s)] >= 0) {
      out.axis_status = static_cast<AxisStatus>(s);
      out.axis_fail_sample = first.axis[static_cast<std::size_t>(s)];
      break;
    }
  }
  m.feasible_modes = m.feasible() ? 1 : 0;
  return out;
}

}  // namespace pkmx
