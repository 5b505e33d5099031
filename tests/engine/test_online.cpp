/// @file test_online.cpp
/// Online evaluation (moving axes along axis paths): constant paths reproduce the offline
/// evaluation exactly; moving paths agree with the core evaluated sample by sample with the
/// paths' own s, sdot, sddot; axis limits and strokes are flagged at the right samples.

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "../core/test_designs.hpp"
#include "../support/route_bits.hpp"
#include "core/evaluate.hpp"
#include "engine/evaluate.hpp"
#include "engine/online.hpp"

namespace pkmx {
namespace {

SampledTrajectory line() {
  return sample_line(Pose(-0.12, -0.08, 0.0), Pose(0.12, 0.1, 0.3), TimeScaling(Profile::quintic),
                     SegmentTiming{0.5, std::nullopt, std::nullopt}, 400.0);
}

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
  const SampledTrajectory traj = line();
  const AxisPathBasis basis(5, traj.duration());
  const AxisPathTable table(basis, traj.t);
  const std::vector<double> v0 = {-0.05, 0.0, -0.08, 0.0, -0.05};
  const std::vector<double> v2 = {0.05, 0.0, 0.08, 0.02, 0.05};
  const AxisPaths paths{&table, {std::span<const double>(v0), {}, std::span<const double>(v2)}};
  const WorkingMode mode = roomy_mode(d, traj);
  OnlineSeries series;
  const OnlineMetrics on = evaluate_online(d, traj, mode, paths, limits(), AxisLimits{}, &series);
  ASSERT_TRUE(on.design.feasible()) << to_string(on.design.status);
  ASSERT_EQ(series.tau.size(), traj.size());
  double peak = 0.0, peak_force = 0.0, peak_speed = 0.0;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    Design dk = d;
    const AxisState a0 = basis.evaluate(v0, traj.t[k]), a2 = basis.evaluate(v2, traj.t[k]);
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
  EXPECT_NEAR(on.peak_axis_speed, peak_speed, 1e-12);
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

}  // namespace
}  // namespace pkmx
