/// @file test_online_problem.cpp
/// The online problem on the optimisation layer: its start is the offline design exactly, the
/// optimum is never worse than that start and lies within every limit (re-checked from the
/// metrics), and the run is identical at 1 and 2 threads.

#include <gtest/gtest.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/task_arena.h>

#include <cmath>
#include <cstring>

#include "../core/test_designs.hpp"
#include "engine/evaluate.hpp"
#include "optimise/driver.hpp"
#include "optimise/online_problem.hpp"

namespace pkmx::opt {
namespace {

struct Scenario {
  Design design = test::paper_like_design();
  SampledTrajectory traj = sample_line(Pose(-0.12, -0.08, 0.0), Pose(0.12, 0.1, 0.3), TimeScaling(Profile::quintic),
                                       SegmentTiming{0.5, std::nullopt, std::nullopt}, 200.0);
  StudyLimits limits;
  OnlineSettings settings;
  WorkingMode mode{7};
  Scenario() {
    design.gravity = Vec2(0.0, -9.81);
    for (Leg& leg : design.legs) leg.carriage_mass = 0.4;
    limits.min_type1_margin = 0.02;
    limits.min_type2_margin = 0.01;
    settings.knots = 5;
    settings.axis_limits.max_speed = 0.5;
    settings.axis_limits.max_acceleration = 8.0;
    settings.axis_limits.max_force = 40.0;
    double margin = -1.0;
    for (const WorkingMode m : all_working_modes()) {
      const DesignMetrics d = evaluate_mode_direct(design, traj, m, limits);
      if (d.feasible() && d.min_type2_margin > margin) {
        margin = d.min_type2_margin;
        mode = m;
      }
    }
  }
};

RunResult run(const OnlineProblem& problem, int threads) {
  DriverSettings s;
  s.algorithm = OptimiseAlgorithm::cmaes;
  s.population = 10;
  s.generations = 12;
  s.seed = 7;
  s.initial = {problem.start()};
  tbb::task_arena arena(threads);
  RunResult r;
  arena.execute([&] { r = optimise(problem, s); });
  return r;
}

TEST(OnlineProblem, StartIsTheOfflineDesign) {
  const Scenario sc;
  const OnlineProblem p(sc.design, sc.mode, sc.traj, {0, 1, 2}, sc.limits, sc.settings);
  const DesignMetrics off = evaluate_mode_direct(sc.design, sc.traj, sc.mode, sc.limits);
  ASSERT_TRUE(off.feasible());
  double f = 0.0;
  std::vector<double> extras(p.info().extra_count());
  const Outcome o = p.evaluate(p.start(), std::span<double>(&f, 1), extras);
  EXPECT_EQ(o.violation, 0.0);
  EXPECT_EQ(f, off.peak_torque);
  EXPECT_EQ(extras[OnlineProblem::extra_peak_axis_speed], 0.0);
}

TEST(OnlineProblem, OptimumNeverWorseThanOfflineAndWithinLimitsAtAnyThreadCount) {
  const Scenario sc;
  const OnlineProblem p(sc.design, sc.mode, sc.traj, {0, 1, 2}, sc.limits, sc.settings);
  const DesignMetrics off = evaluate_mode_direct(sc.design, sc.traj, sc.mode, sc.limits);
  const RunResult one = run(p, 1);
  ASSERT_NE(one.best, npos);
  const double best = one.trace.f_row(one.best)[0];
  EXPECT_LE(best, off.peak_torque);
  const OnlineMetrics m = p.metrics(one.trace.x_row(one.best));
  EXPECT_TRUE(m.feasible());
  EXPECT_EQ(m.design.peak_torque, best);
  EXPECT_LE(m.peak_axis_speed, sc.settings.axis_limits.max_speed);
  EXPECT_LE(m.peak_axis_acceleration, sc.settings.axis_limits.max_acceleration);
  EXPECT_LE(m.peak_force, sc.settings.axis_limits.max_force);
  EXPECT_LE(m.stroke_excess, 0.0);
  EXPECT_GE(m.design.min_type1_margin, sc.limits.min_type1_margin);
  EXPECT_GE(m.design.min_type2_margin, sc.limits.min_type2_margin);
  const RunResult two = run(p, 2);
  ASSERT_EQ(one.trace.size(), two.trace.size());
  EXPECT_EQ(one.trace.x, two.trace.x);
  EXPECT_EQ(0, std::memcmp(one.trace.f.data(), two.trace.f.data(), one.trace.f.size() * sizeof(double)));
  EXPECT_EQ(one.best, two.best);
}

}  // namespace
}  // namespace pkmx::opt
