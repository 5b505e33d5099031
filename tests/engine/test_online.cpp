/// @file test_online.cpp
/// Online evaluation (moving axes along axis paths): constant paths reproduce the offline
/// evaluation exactly; moving paths agree with the core evaluated sample by sample with the
/// paths' own s, sdot, sddot; axis limits and strokes are flagged at the right samples; the
/// lanes route gives the scalar reference route's bits; the energy is the trapezoid sum of the
/// per-sample power.

#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <cmath>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "../core/test_designs.hpp"
#include "../support/dispatch_targets.hpp"
#include "../support/route_bits.hpp"
#include "core/buildable.hpp"
#include "core/pose_kernel.hpp"
#include "core/evaluate.hpp"
#include "engine/evaluate.hpp"
#include "engine/online.hpp"

namespace pkmx {
namespace {

SampledTrajectory line() {
  return sample_line(Pose(-0.12, -0.08, 0.0), Pose(0.12, 0.1, 0.3), TimeScaling(Profile::quintic),
                     SegmentTiming{0.5, std::nullopt, std::nullopt}, 400.0);
}

/// The tests' moving case: line(), axes 1 and 3 on five control values each, axis 2 at rest.
struct MovingLine {
  SampledTrajectory traj = line();
  AxisPathBasis basis{5, traj.duration()};
  AxisPathTable table{basis, traj.t};
  std::vector<double> v0 = {-0.05, 0.0, -0.08, 0.0, -0.05};
  std::vector<double> v2 = {0.05, 0.0, 0.08, 0.02, 0.05};
  AxisPaths paths() const { return {&table, {std::span<const double>(v0), {}, std::span<const double>(v2)}}; }
};

Design design() {
  Design d = test::paper_like_design();
  d.gravity = Vec2(0.0, -9.81);
  for (Leg& leg : d.legs) leg.carriage_mass = 0.4;
  return d;
}

StudyLimits limits() {
  StudyLimits l;
  l.min_type1_margin = 0.02;
  l.min_type2_margin = 0.01;
  return l;
}

/// The offline-feasible mode with the largest Type II margin (the moving-axis tests need room).
WorkingMode roomy_mode(const Design& d, const SampledTrajectory& traj) {
  WorkingMode best{7};
  double margin = -1.0;
  for (const WorkingMode mode : all_working_modes()) {
    const DesignMetrics m = evaluate_mode_direct(d, traj, mode, limits());
    if (m.feasible() && m.min_type2_margin > margin) {
      margin = m.min_type2_margin;
      best = mode;
    }
  }
  EXPECT_GT(margin, 0.05);
  return best;
}

TEST(Online, ConstantPathsReproduceTheOfflineEvaluationExactly) {
  const Design d = design();
  const SampledTrajectory traj = line();
  const AxisPathBasis basis(6, traj.duration());
  const AxisPathTable table(basis, traj.t);
  std::array<std::vector<double>, 3> v;
  AxisPaths paths{&table, {}};
  for (std::size_t i = 0; i < 3; ++i) {
    v[i].assign(6, d.legs[i].offset);
    paths.values[i] = v[i];
  }
  for (const WorkingMode mode : all_working_modes()) {
    const DesignMetrics off = evaluate_mode_direct(d, traj, mode, limits());
    const OnlineMetrics on = evaluate_online(d, traj, mode, paths, limits(), AxisLimits{});
    EXPECT_EQ(on.design.status, off.status) << mode.to_string();
    EXPECT_EQ(on.design.fail_sample, off.fail_sample);
    if (std::isnan(off.peak_torque)) {
      EXPECT_TRUE(std::isnan(on.design.peak_torque));
    } else {
      EXPECT_TRUE(test::same_route_value(on.design.peak_torque, off.peak_torque));
      EXPECT_EQ(on.design.peak_sample, off.peak_sample);
      EXPECT_TRUE(test::same_route_value(on.design.min_type2_margin, off.min_type2_margin));
      EXPECT_EQ(on.peak_axis_speed, 0.0);
      EXPECT_EQ(on.peak_axis_acceleration, 0.0);
      // Holding forces: the carriages' weight along the rails at least contributes.
      EXPECT_GT(on.peak_force, 0.0);
    }
    EXPECT_TRUE(test::same_route_value(on.design.min_type1_margin, off.min_type1_margin));
  }
}

TEST(Online, MovingPathsMatchTheCoreSampleBySample) {
  const Design d = design();
  const MovingLine f;
  const SampledTrajectory& traj = f.traj;
  const AxisPaths paths = f.paths();
  const WorkingMode mode = roomy_mode(d, traj);
  OnlineSeries series;
  const OnlineMetrics on = evaluate_online(d, traj, mode, paths, limits(), AxisLimits{}, &series);
  ASSERT_TRUE(on.design.feasible()) << to_string(on.design.status);
  ASSERT_EQ(series.tau.size(), traj.size());
  double peak = 0.0, peak_force = 0.0, peak_speed = 0.0;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    Design dk = d;
    const AxisState a0 = f.basis.evaluate(f.v0, traj.t[k]), a2 = f.basis.evaluate(f.v2, traj.t[k]);
    dk.legs[0].offset = a0.s;
    dk.legs[2].offset = a2.s;
    const AxisMotion ax{Vec3(a0.s_dot, 0.0, a2.s_dot), Vec3(a0.s_ddot, 0.0, a2.s_ddot)};
    const PoseEvaluation ev = evaluate_pose(dk, traj.p[k], traj.pdot[k], traj.pddot[k], mode, false, &ax);
    ASSERT_TRUE(ev.ok());
    EXPECT_LT((ev.tau - series.tau[k]).norm(), 1e-9 * (1.0 + ev.tau.norm()));
    EXPECT_LT((ev.force - series.force[k]).norm(), 1e-9 * (1.0 + ev.force.norm()));
    EXPECT_EQ(series.s[k](1), d.legs[1].offset);
    peak = std::max(peak, ev.tau.cwiseAbs().maxCoeff());
    peak_force = std::max(peak_force, ev.force.cwiseAbs().maxCoeff());
    peak_speed = std::max({peak_speed, std::abs(a0.s_dot), std::abs(a2.s_dot)});
  }
  EXPECT_NEAR(on.design.peak_torque, peak, 1e-9 * peak);
  EXPECT_NEAR(on.peak_force, peak_force, 1e-9 * peak_force);
  // The peak speed is the paths' over the whole motion: at least the samples', and what a dense
  // evaluation by the basis finds.
  double dense_speed = 0.0;
  for (int i = 0; i <= 20000; ++i) {
    const double t = traj.duration() * i / 20000.0;
    dense_speed = std::max({dense_speed, std::abs(f.basis.evaluate(f.v0, t).s_dot), std::abs(f.basis.evaluate(f.v2, t).s_dot)});
  }
  EXPECT_GE(on.peak_axis_speed, peak_speed);
  EXPECT_NEAR(on.peak_axis_speed, dense_speed, 1e-7 * dense_speed);
  EXPECT_GT(on.peak_axis_speed, 0.1);
  // The moving axes change the torques.
  const DesignMetrics off = evaluate_mode_direct(d, traj, mode, limits());
  EXPECT_GT(std::abs(off.peak_torque - on.design.peak_torque), 1e-3);
}

TEST(Online, AxisLimitsAndStrokeAreFlagged) {
  const Design d = design();
  const SampledTrajectory traj = line();
  const AxisPathBasis basis(6, traj.duration());
  const AxisPathTable table(basis, traj.t);
  const std::vector<double> v = {0.0, 0.05, -0.05, 0.05, -0.03, 0.0};
  const AxisPaths paths{&table, {std::span<const double>(v), {}, {}}};
  const WorkingMode mode = roomy_mode(d, traj);
  const OnlineMetrics free = evaluate_online(d, traj, mode, paths, limits(), AxisLimits{});
  ASSERT_TRUE(free.feasible());
  AxisLimits l;
  l.max_speed = 0.9 * free.peak_axis_speed;
  EXPECT_EQ(evaluate_online(d, traj, mode, paths, limits(), l).axis_status, AxisStatus::speed);
  l = AxisLimits{};
  l.max_acceleration = 0.9 * free.peak_axis_acceleration;
  EXPECT_EQ(evaluate_online(d, traj, mode, paths, limits(), l).axis_status, AxisStatus::acceleration);
  l = AxisLimits{};
  l.max_force = 0.9 * free.peak_force;
  const OnlineMetrics f = evaluate_online(d, traj, mode, paths, limits(), l);
  EXPECT_EQ(f.axis_status, AxisStatus::force);
  EXPECT_FALSE(f.feasible());
  EXPECT_TRUE(f.design.feasible());
  // A path outside the stroke (control values beyond stroke / 2 = 0.1) is flagged.
  const std::vector<double> out = {0.0, 0.2, 0.2, 0.2, 0.2, 0.0};
  Design wide = d;
  wide.legs[0].stroke = 0.2;
  const OnlineMetrics s =
      evaluate_online(wide, traj, mode, AxisPaths{&table, {std::span<const double>(out), {}, {}}},
                      limits(), AxisLimits{});
  EXPECT_GT(s.stroke_excess, 0.05);
  EXPECT_EQ(s.axis_status, AxisStatus::stroke);
  EXPECT_GT(s.axis_fail_sample, 0);
}


// The axes' speed and acceleration between the samples: on a 40 Hz line the samples miss the
// path's peaks; the evaluation reports the continuous ones (a dense evaluation by the basis
// agrees), and a limit between the samples' peak and the path's fails at the sample before
// the path's peak, on both routes.
TEST(Online, AxisLimitsHoldBetweenTheSamples) {
  const Design d = design();
  const SampledTrajectory traj = sample_line(Pose(-0.12, -0.08, 0.0), Pose(0.12, 0.1, 0.3), TimeScaling(Profile::quintic),
                                             SegmentTiming{0.5, std::nullopt, std::nullopt}, 40.0);
  ASSERT_EQ(traj.size(), 21U);
  const AxisPathBasis basis(6, traj.duration());
  const AxisPathTable table(basis, traj.t);
  const std::vector<double> v = {0.0, 0.05, -0.05, 0.05, -0.03, 0.0};
  const AxisPaths paths{&table, {std::span<const double>(v), {}, {}}};
  const WorkingMode mode = roomy_mode(d, line());
  OnlineSeries series;
  const OnlineMetrics free = evaluate_online(d, traj, mode, paths, limits(), AxisLimits{}, &series);
  ASSERT_TRUE(free.feasible());
  double sampled_speed = 0.0, sampled_accel = 0.0;
  for (std::size_t k = 0; k < series.s_dot.size(); ++k) {
    sampled_speed = std::max(sampled_speed, std::abs(series.s_dot[k].x()));
    sampled_accel = std::max(sampled_accel, std::abs(series.s_ddot[k].x()));
  }
  double dense_speed = 0.0, dense_accel = 0.0;
  for (int i = 0; i <= 100000; ++i) {
    const AxisState a = basis.evaluate(v, traj.duration() * i / 100000.0);
    dense_speed = std::max(dense_speed, std::abs(a.s_dot));
    dense_accel = std::max(dense_accel, std::abs(a.s_ddot));
  }
  EXPECT_NEAR(free.peak_axis_speed, dense_speed, 1e-7 * dense_speed);
  EXPECT_NEAR(free.peak_axis_acceleration, dense_accel, 1e-7 * dense_accel);
  EXPECT_GT(free.peak_axis_speed, sampled_speed * (1.0 + 1e-4));  // the samples miss the peaks
  EXPECT_GT(free.peak_axis_acceleration, sampled_accel * (1.0 + 1e-4));
  AxisLimits l;
  l.max_acceleration = 0.5 * (sampled_accel + free.peak_axis_acceleration);
  for (const bool lanes : {true, false}) {
    const OnlineMetrics m = lanes ? evaluate_online(d, traj, mode, paths, limits(), l)
                                  : evaluate_online_scalar(d, traj, mode, paths, limits(), l);
    EXPECT_EQ(m.axis_status, AxisStatus::acceleration) << lanes;
    EXPECT_FALSE(m.feasible()) << lanes;
    ASSERT_GE(m.axis_fail_sample, 0);
    // The sample before the path's peak: the peak lies between it and the next.
    const AxisPathTable::Extremes e = table.continuous_extremes(v, 0.0, 0.0);
    EXPECT_LE(traj.t[static_cast<std::size_t>(m.axis_fail_sample)], e.accel_t);
    EXPECT_GT(traj.t[static_cast<std::size_t>(m.axis_fail_sample) + 1], e.accel_t);
    EXPECT_EQ(m.peak_axis_acceleration, free.peak_axis_acceleration) << lanes;
  }
  l = AxisLimits{};
  l.max_speed = 0.5 * (sampled_speed + free.peak_axis_speed);
  EXPECT_EQ(evaluate_online(d, traj, mode, paths, limits(), l).axis_status, AxisStatus::speed);
  l.max_speed = free.peak_axis_speed * (1.0 + 1e-9);
  l.max_acceleration = free.peak_axis_acceleration * (1.0 + 1e-9);
  EXPECT_TRUE(evaluate_online(d, traj, mode, paths, limits(), l).feasible());
}

/// A random machine around the paper's: rails in any direction, gravity in the plane or none,
/// carriages of random mass on some legs, strokes that the random paths sometimes leave.
Design random_online_design(std::mt19937_64& rng, int k) {
  std::uniform_real_distribution<double> u(-1, 1);
  Design d = test::paper_like_design();
  for (Leg& leg : d.legs) {
    leg.base0 += 0.05 * Vec2(u(rng), u(rng));
    const double a = 3 * u(rng);
    leg.rail = Vec2(std::cos(a), std::sin(a));
    leg.offset = 0.1 * u(rng);
    leg.stroke = 0.3 + 0.1 * u(rng);
    leg.crank.mass *= 1 + 0.3 * u(rng);
    leg.coupler.mass *= 1 + 0.3 * u(rng);
    leg.carriage_mass = k % 3 == 0 ? 0.0 : 0.5 + 0.5 * u(rng);
  }
  d.gravity = k % 4 == 0 ? Vec2(0, 0) : k % 4 == 1 ? Vec2(0, -9.81) : Vec2(3 * u(rng), 3 * u(rng));
  return d;
}

void expect_same_metrics(const OnlineMetrics& a, const OnlineMetrics& b, const std::string& where) {
  using test::same_route_value;
  const DesignMetrics &m = a.design, &n = b.design;
  ASSERT_EQ(m.status, n.status) << where;
  EXPECT_EQ(m.fail_sample, n.fail_sample) << where;
  EXPECT_EQ(m.mode, n.mode) << where;
  EXPECT_EQ(m.peak_sample, n.peak_sample) << where;
  EXPECT_EQ(m.peak_motor, n.peak_motor) << where;
  EXPECT_EQ(m.feasible_modes, n.feasible_modes) << where;
  // How far a torque amplifies a rounding difference (PKMX_NATIVE only): 1 / the margins.
  const double c = 1.0 / std::max(1e-300, std::min(n.min_type1_margin, n.min_type2_margin));
  EXPECT_TRUE(same_route_value(m.peak_torque, n.peak_torque, c)) << where;
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_TRUE(same_route_value(m.peak_torque_motor[i], n.peak_torque_motor[i], c)) << where;
    EXPECT_TRUE(same_route_value(m.rms_torque[i], n.rms_torque[i], c)) << where;
    EXPECT_TRUE(same_route_value(a.peak_force_axis[i], b.peak_force_axis[i], c)) << where;
  }
  EXPECT_TRUE(same_route_value(m.min_type1_margin, n.min_type1_margin)) << where;
  EXPECT_TRUE(same_route_value(m.min_type2_margin, n.min_type2_margin)) << where;
  EXPECT_EQ(a.axis_status, b.axis_status) << where;
  EXPECT_EQ(a.axis_fail_sample, b.axis_fail_sample) << where;
  EXPECT_EQ(a.evaluated, b.evaluated) << where;
  EXPECT_TRUE(same_route_value(a.peak_force, b.peak_force, c)) << where;
  EXPECT_TRUE(same_route_value(a.energy, b.energy, c)) << where;
  EXPECT_TRUE(same_route_value(a.peak_axis_speed, b.peak_axis_speed)) << where;
  EXPECT_TRUE(same_route_value(a.peak_axis_acceleration, b.peak_axis_acceleration)) << where;
  EXPECT_TRUE(same_route_value(a.stroke_excess, b.stroke_excess)) << where;
}

void expect_same_series(const OnlineSeries& a, const OnlineSeries& b, double c, const std::string& where) {
  using test::same_route_value;
  ASSERT_EQ(a.tau.size(), b.tau.size()) << where;
  for (std::size_t k = 0; k < a.tau.size(); ++k) {
    const std::string at = where + " sample " + std::to_string(k);
    EXPECT_TRUE(same_route_value(a.s[k], b.s[k])) << at;
    EXPECT_TRUE(same_route_value(a.s_dot[k], b.s_dot[k])) << at;
    EXPECT_TRUE(same_route_value(a.s_ddot[k], b.s_ddot[k])) << at;
    EXPECT_TRUE(same_route_value(a.tau[k], b.tau[k], c)) << at;
    EXPECT_TRUE(same_route_value(a.force[k], b.force[k], c)) << at;
    EXPECT_TRUE(same_route_value(a.theta[k], b.theta[k])) << at;
    EXPECT_TRUE(same_route_value(a.theta_dot[k], b.theta_dot[k], c)) << at;
    EXPECT_TRUE(same_route_value(a.type1_margin[k], b.type1_margin[k])) << at;
    EXPECT_TRUE(same_route_value(a.type2_margin[k], b.type2_margin[k])) << at;
    EXPECT_TRUE(same_route_value(a.det_Jp[k], b.det_Jp[k])) << at;
  }
}

// The lanes route (evaluate_online) against the scalar reference (evaluate_online_scalar), on
// every Highway target compiled in and supported, each forced in turn: random designs, modes,
// sets of moving axes, paths (some leaving the workspace, the stroke or the axis limits),
// gravity and carriage masses; every metric and the series, bit for bit in the portable build.
TEST(Online, LanesGiveTheScalarRouteBits) {
  const SampledTrajectory traj = line();
  std::set<std::string> targets;
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    hwy::SetSupportedTargetsForTest(target);
    const std::string name = pose_kernel::dispatch_target_name();
    targets.insert(name);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1, 1);
    std::map<DesignStatus, int> statuses;
    std::map<AxisStatus, int> axis_statuses;
    for (int k = 0; k < 160; ++k) {
      const Design d = random_online_design(rng, k);
      const int knots = 3 + k % 6;
      const AxisPathBasis basis(knots, traj.duration());
      const AxisPathTable table(basis, traj.t);
      std::array<std::vector<double>, 3> v;
      AxisPaths paths{&table, {}};
      const int moving = 1 + k % 7;  // bit i: axis i moves
      const double amplitude = k % 5 == 0 ? 0.4 : 0.12;
      for (std::size_t i = 0; i < 3; ++i) {
        if (!(moving & (1 << i))) continue;
        for (int j = 0; j < knots; ++j) v[i].push_back(d.legs[i].offset + amplitude * u(rng));
        paths.values[i] = v[i];
      }
      StudyLimits lim = limits();
      if (k % 6 == 1) lim.max_torque = 5.0;
      AxisLimits axis;
      if (k % 4 == 2) axis = AxisLimits{1.0, 10.0, 50.0};
      const WorkingMode mode{static_cast<std::uint8_t>(k % 8)};
      const std::string where = name + " case " + std::to_string(k);
      OnlineSeries sa, sb;
      const OnlineMetrics a = evaluate_online(d, traj, mode, paths, lim, axis, &sa);
      const OnlineMetrics b = evaluate_online_scalar(d, traj, mode, paths, lim, axis, &sb);
      expect_same_metrics(a, b, where);
      const double c = 1.0 / std::max(1e-300, std::min(b.design.min_type1_margin, b.design.min_type2_margin));
      expect_same_series(sa, sb, c, where);
      // Without the series, and with the trajectory in lanes given: the same.
      const TrajectoryLanes trig(traj);
      expect_same_metrics(evaluate_online(d, traj, mode, paths, lim, axis, nullptr, &trig), b, where + " (trig)");
      ++statuses[b.design.status];
      ++axis_statuses[b.axis_status];
    }
    EXPECT_GE(statuses[DesignStatus::feasible], 10) << name;
    EXPECT_GE(statuses[DesignStatus::unreachable] + statuses[DesignStatus::type1] + statuses[DesignStatus::type2], 10)
        << name;
    EXPECT_GE(axis_statuses[AxisStatus::ok], 10) << name;
    EXPECT_GE(axis_statuses[AxisStatus::stroke], 5) << name;
  }
  test::end_of_forced_targets(targets);
}

// The energy is sum_k w_k (sum_i |tau_i thetadot_i| + sum_{i moving} |F_i sdot_i|) with the
// trapezoid weights on t, recomputed here from the series; NaN once a sample fails.
TEST(Online, EnergyIsTheTrapezoidSumOfThePower) {
  const Design d = design();
  const MovingLine f;
  const SampledTrajectory& traj = f.traj;
  const AxisPathTable& table = f.table;
  const AxisPaths paths = f.paths();
  const WorkingMode mode = roomy_mode(d, traj);
  for (const bool scalar : {false, true}) {
    OnlineSeries series;
    const OnlineMetrics on = scalar ? evaluate_online_scalar(d, traj, mode, paths, limits(), AxisLimits{}, &series)
                                    : evaluate_online(d, traj, mode, paths, limits(), AxisLimits{}, &series);
    ASSERT_TRUE(on.design.feasible());
    ASSERT_EQ(series.theta_dot.size(), traj.size());
    const std::size_t n = traj.size();
    double energy = 0.0, rotary = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      const double t_prev = traj.t[k == 0 ? 0 : k - 1], t_next = traj.t[k + 1 == n ? n - 1 : k + 1];
      const double w = 0.5 * (t_next - t_prev);
      double p_rot = 0.0, p_lin = 0.0;
      for (int i = 0; i < 3; ++i) p_rot += std::abs(series.tau[k](i) * series.theta_dot[k](i));
      for (const int i : {0, 2}) p_lin += std::abs(series.force[k](i) * series.s_dot[k](i));
      energy += w * (p_rot + p_lin);
      rotary += w * p_rot;
      // The series' crank rates are the moving-base rates: the core's, sample by sample.
      Design dk = d;
      dk.legs[0].offset = series.s[k](0);
      dk.legs[2].offset = series.s[k](2);
      const AxisMotion ax{series.s_dot[k], series.s_ddot[k]};
      const PoseEvaluation ev = evaluate_pose(dk, traj.p[k], traj.pdot[k], traj.pddot[k], mode, false, &ax);
      EXPECT_TRUE(test::same_route_value(ev.rates.theta_dot, series.theta_dot[k])) << k;
    }
    EXPECT_NEAR(on.energy, energy, 1e-12 * energy);
    EXPECT_GT(energy, rotary);  // the moving axes do work
    EXPECT_GT(rotary, 0.0);
  }
  // The weights: half intervals at the ends, the whole one between.
  const std::vector<double> t = {0.0, 0.1, 0.3, 0.6};
  EXPECT_EQ(trapezoid_weight(t, 0), 0.05);
  EXPECT_DOUBLE_EQ(trapezoid_weight(t, 1), 0.15);
  EXPECT_DOUBLE_EQ(trapezoid_weight(t, 2), 0.25);
  EXPECT_DOUBLE_EQ(trapezoid_weight(t, 3), 0.15);
  EXPECT_EQ(trapezoid_weight(std::vector<double>{1.0}, 0), 0.0);
  // A path that leaves the workspace: no energy, like no peak force.
  const std::vector<double> far = {0.0, 2.0, 2.0, 2.0, 0.0};
  const OnlineMetrics bad =
      evaluate_online(d, traj, mode, AxisPaths{&table, {std::span<const double>(far), {}, {}}}, limits(), AxisLimits{});
  EXPECT_FALSE(bad.design.feasible());
  EXPECT_TRUE(std::isnan(bad.energy));
  EXPECT_TRUE(std::isnan(bad.peak_force));
}


/// A design with link widths and resolutions, so that every buildable measure is non-trivial.
Design build_design() {
  Design d = design();
  for (int i = 0; i < 3; ++i) {
    d.build[i].crank.width = 0.015;
    d.build[i].coupler.width = 0.01;
    d.build[i].crank_resolution = 3.8e-4;
    d.build[i].carriage_resolution = 5e-6;
  }
  d.platform_shape.width = 0.01;
  return d;
}

void expect_same_build(const BuildMetrics& a, const BuildMetrics& b) {
  auto same = [](double x, double y) { return (std::isnan(x) && std::isnan(y)) || x == y; };
  EXPECT_EQ(a.evaluated, b.evaluated);
  EXPECT_TRUE(same(a.min_clearance, b.min_clearance));
  EXPECT_EQ(a.min_clearance_sample, b.min_clearance_sample);
  EXPECT_EQ(a.min_clearance_body_a, b.min_clearance_body_a);
  EXPECT_EQ(a.min_clearance_body_b, b.min_clearance_body_b);
  EXPECT_TRUE(same(a.min_link_clearance, b.min_link_clearance));
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(same(a.elbow_min[i], b.elbow_min[i]));
    EXPECT_TRUE(same(a.elbow_max[i], b.elbow_max[i]));
    EXPECT_TRUE(same(a.platform_joint_min[i], b.platform_joint_min[i]));
    EXPECT_TRUE(same(a.platform_joint_max[i], b.platform_joint_max[i]));
  }
  EXPECT_TRUE(same(a.max_position_error, b.max_position_error));
  EXPECT_TRUE(same(a.max_orientation_error, b.max_orientation_error));
  EXPECT_TRUE(same(a.min_dexterity, b.min_dexterity));
  EXPECT_TRUE(same(a.max_motor_speed, b.max_motor_speed));
  EXPECT_TRUE(same(a.max_motor_acceleration, b.max_motor_acceleration));
  EXPECT_TRUE(same(a.footprint_area, b.footprint_area));
  EXPECT_EQ(a.position_error_sample, b.position_error_sample);
  EXPECT_EQ(a.dexterity_sample, b.dexterity_sample);
  EXPECT_EQ(a.motor_speed_sample, b.motor_speed_sample);
}

TEST(OnlineBuildable, AxesAtRestGiveTheOfflineMeasuresBitForBit) {
  const Design d = build_design();
  const SampledTrajectory traj = line();
  const AxisPathBasis basis(6, traj.duration());
  const AxisPathTable table(basis, traj.t);
  std::array<std::vector<double>, 3> v;
  std::array<std::span<const double>, 3> constant{};
  for (std::size_t i = 0; i < 3; ++i) {
    v[i].assign(6, d.legs[i].offset);
    constant[i] = v[i];
  }
  const std::array<bool, 3> moving{true, false, true};
  for (const WorkingMode mode : all_working_modes()) {
    const BuildMetrics off = evaluate_build(d, traj, mode, moving);
    expect_same_build(evaluate_build(d, traj, mode, moving, &table, {}), off);
    expect_same_build(evaluate_build(d, traj, mode, moving, &table, constant), off);
    expect_same_build(evaluate_build(d, traj, mode, moving, nullptr, constant), off);
  }
}

TEST(OnlineBuildable, MeasuresFollowTheMovingAxes) {
  const Design d = build_design();
  const MovingLine f;
  const SampledTrajectory& traj = f.traj;
  const AxisPathTable& table = f.table;
  const AxisPaths paths = f.paths();
  const std::array<bool, 3> moving{true, false, true};
  const WorkingMode mode = roomy_mode(d, traj);
  const BuildMetrics b = evaluate_build(d, traj, mode, moving, &table, paths.values);
  ASSERT_TRUE(b.evaluated);
  // The reference: every sample from the core with the design's axes where the paths put them
  // (the paths evaluated by the basis, not the table), no pair skipped, the motor rates from
  // the online evaluation (its kernel, another route to the moving-base rates).
  OnlineSeries series;
  const OnlineMetrics on = evaluate_online(d, traj, mode, paths, limits(), AxisLimits{}, &series);
  ASSERT_TRUE(on.design.feasible()) << to_string(on.design.status);
  double clearance = std::numeric_limits<double>::infinity(), position = 0.0, orientation = 0.0, dex = 1.0, speed = 0.0;
  std::int32_t clearance_k = -1, position_k = -1;
  Box box;
  add_rail_footprint(box, d, moving);
  for (std::size_t k = 0; k < traj.size(); ++k) {
    Design dk = d;
    dk.legs[0].offset = f.basis.evaluate(f.v0, traj.t[k]).s;
    dk.legs[2].offset = f.basis.evaluate(f.v2, traj.t[k]).s;
    const IkResult ik = inverse_kinematics(dk, traj.p[k], mode);
    ASSERT_TRUE(ik.reachable);
    const Jacobians jac = jacobians(dk, traj.p[k], ik);
    const PoseClearance c = pose_clearance(dk, ik);
    if (c.all.value < clearance - 1e-12) {
      clearance = c.all.value;
      clearance_k = static_cast<std::int32_t>(k);
    }
    const PoseError e = resolution_error_vertices(dk, ik, jac, moving);
    if (e.position > position + 1e-15) {
      position = e.position;
      position_k = static_cast<std::int32_t>(k);
    }
    orientation = std::max(orientation, e.orientation);
    dex = std::min(dex, dexterity(dk, jac));
    speed = std::max(speed, series.theta_dot[k].cwiseAbs().maxCoeff());
    add_pose_footprint(box, dk, ik);
  }
  EXPECT_NEAR(b.min_clearance, clearance, 1e-12);
  EXPECT_EQ(b.min_clearance_sample, clearance_k);
  EXPECT_NEAR(b.max_position_error, position, 1e-12 * position);
  EXPECT_EQ(b.position_error_sample, position_k);
  EXPECT_NEAR(b.max_orientation_error, orientation, 1e-12 * orientation);
  EXPECT_NEAR(b.min_dexterity, dex, 1e-12);
  EXPECT_NEAR(b.max_motor_speed, speed, 1e-9 * speed);
  EXPECT_NEAR(b.footprint_area, box.area(), 1e-12);
  // The moving axes change the measures: the motor speeds with moving bases are not the
  // offline ones.
  const BuildMetrics rest = evaluate_build(d, traj, mode, moving);
  EXPECT_GT(std::abs(rest.max_motor_speed - b.max_motor_speed), 1e-3);
  // (The other extremes sit at the ends of the motion, where the paths are at the offsets.)
}

}  // namespace
}  // namespace pkmx
