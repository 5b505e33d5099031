/// @file test_online_nlp.cpp
/// The gradient stage of the online search: the Jacobian of the torques and the gradients of
/// every cost against central finite differences of the ordinary evaluation (random designs,
/// modes, moving axes, gravity, carriage mass); SLSQP returns a feasible point no worse than
/// its start, re-checked by the ordinary evaluation; its trace rows are ordinary evaluations.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "../core/test_designs.hpp"
#include "engine/evaluate.hpp"
#include "optimise/online_nlp.hpp"

namespace pkmx::opt {
namespace {

struct Scenario {
  Design design = test::paper_like_design();
  SampledTrajectory traj;
  StudyLimits limits;
  OnlineSettings settings;
  WorkingMode mode{7};
  std::vector<int> active;

  explicit Scenario(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    traj = sample_line(Pose(-0.12 + 0.03 * u(rng), -0.08, 0.0), Pose(0.12, 0.1 + 0.03 * u(rng), 0.3 * u(rng)),
                       TimeScaling(Profile::quintic), SegmentTiming{0.5, std::nullopt, std::nullopt}, 200.0);
    design.gravity = seed % 2 ? Vec2(0.0, -9.81) : Vec2::Zero();
    for (Leg& leg : design.legs) {
      leg.carriage_mass = 0.2 + 0.3 * (1.0 + u(rng));
      leg.offset = 0.05 * u(rng);
    }
    limits.min_type1_margin = 0.02;
    limits.min_type2_margin = 0.01;
    settings.knots = 5 + static_cast<int>(seed % 3);
    settings.axis_limits.max_speed = 0.5;
    settings.axis_limits.max_acceleration = 8.0;
    double margin = -1.0;
    for (const WorkingMode m : all_working_modes()) {
      const DesignMetrics d = evaluate_mode_direct(design, traj, m, limits);
      if (d.feasible() && d.min_type2_margin > margin) {
        margin = d.min_type2_margin;
        mode = m;
      }
    }
    const int pattern = static_cast<int>(seed % 4);
    active = pattern == 0 ? std::vector<int>{0, 1, 2} : pattern == 1 ? std::vector<int>{1} : pattern == 2 ? std::vector<int>{0, 2} : std::vector<int>{2};
  }
};

/// A moving point near the start: small random control values around the offsets.
std::vector<double> moving_point(const OnlineProblem& p, std::uint64_t seed, double spread) {
  std::mt19937_64 rng(seed * 31 + 1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> x = p.start();
  for (double& v : x) v += spread * u(rng);
  return x;
}

TEST(OnlineNlp, TorqueJacobianMatchesFiniteDifferences) {
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const Scenario sc(seed);
    const OnlineProblem p(sc.design, sc.mode, sc.traj, sc.active, sc.limits, sc.settings);
    const std::vector<double> x = moving_point(p, seed, 0.01);
    std::vector<double> tau;
    BandedJacobian banded;
    ASSERT_TRUE(online_torque_jacobian(p, x, tau, banded)) << seed;
    const std::vector<double> jac = banded.dense();
    const std::size_t n = x.size();
    // The value part is the ordinary evaluation's torque.
    OnlineSeries series;
    (void)p.metrics(x, &series);
    ASSERT_EQ(series.tau.size() * 3, tau.size());
    for (std::size_t k = 0; k < series.tau.size(); ++k)
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(tau[3 * k + static_cast<std::size_t>(i)], series.tau[k](i), 1e-10);
    const double h = 1e-6;
    double worst = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      std::vector<double> xp = x, xm = x;
      xp[j] += h;
      xm[j] -= h;
      OnlineSeries sp, sm;
      (void)p.metrics(xp, &sp);
      (void)p.metrics(xm, &sm);
      ASSERT_EQ(sp.tau.size(), series.tau.size());
      ASSERT_EQ(sm.tau.size(), series.tau.size());
      for (std::size_t k = 0; k < series.tau.size(); ++k) {
        for (int i = 0; i < 3; ++i) {
          const double fd = (sp.tau[k](i) - sm.tau[k](i)) / (2.0 * h);
          const double g = jac[(3 * k + static_cast<std::size_t>(i)) * n + j];
          const double err = std::abs(g - fd) / (1.0 + std::abs(fd));
          worst = std::max(worst, err);
          EXPECT_LE(err, 1e-6) << "seed " << seed << " sample " << k << " motor " << i << " variable " << j;
        }
      }
    }
    RecordProperty("worst_relative_error_seed_" + std::to_string(seed), std::to_string(worst));
  }
}

TEST(OnlineNlp, CostGradientsMatchFiniteDifferences) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const Scenario sc(seed);
    const OnlineProblem p(sc.design, sc.mode, sc.traj, sc.active, sc.limits, sc.settings);
    const std::vector<double> x = moving_point(p, seed, 0.01);
    for (const OnlineCost cost : {OnlineCost::energy, OnlineCost::rms_torque, OnlineCost::peak_torque, OnlineCost::peak_force}) {
      double value = 0.0;
      std::vector<double> g(x.size());
      ASSERT_TRUE(online_cost_gradient(p, cost, x, value, g));
      EXPECT_NEAR(value, cost_value(p.metrics(x), cost), 1e-10 * (1.0 + std::abs(value))) << to_string(cost);
      const double h = 1e-7;
      for (std::size_t j = 0; j < x.size(); ++j) {
        std::vector<double> xp = x, xm = x;
        xp[j] += h;
        xm[j] -= h;
        const double fd = (cost_value(p.metrics(xp), cost) - cost_value(p.metrics(xm), cost)) / (2.0 * h);
        // The peak and the absolute values are smooth where no sample changes sign or rank
        // within h, which holds at random points; the energy's kinks are where a power is 0.
        EXPECT_NEAR(g[j], fd, 1e-6 * (1.0 + std::abs(fd))) << to_string(cost) << " seed " << seed << " variable " << j;
      }
    }
  }
}

TEST(OnlineNlp, ReturnsAFeasiblePointNoWorseThanItsStart) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const Scenario sc(seed);
    for (const OnlineCost cost : {OnlineCost::peak_torque, OnlineCost::rms_torque, OnlineCost::energy}) {
      OnlineSettings settings = sc.settings;
      settings.costs = {cost};
      const OnlineProblem p(sc.design, sc.mode, sc.traj, sc.active, sc.limits, settings);
      const std::vector<double> x0 = p.start();
      const OnlineMetrics m0 = p.metrics(x0);
      ASSERT_TRUE(m0.feasible());
      Trace trace(p.info());
      OnlineNlpSettings ns;
      ns.nlp.max_evaluations = 60;
      const OnlineNlpResult r = solve_online_nlp(p, x0, ns, &trace, 3);
      ASSERT_TRUE(r.feasible) << to_string(cost);
      // Re-evaluated by the ordinary evaluation: feasible, its cost as reported, no worse.
      const OnlineMetrics m = p.metrics(r.x);
      EXPECT_TRUE(m.feasible());
      EXPECT_EQ(cost_value(m, cost), r.cost);
      EXPECT_LE(r.cost, cost_value(m0, cost));
      for (const double v : r.x) {
        EXPECT_GE(v, p.info().lower[0]);
        EXPECT_LE(v, p.info().upper[0]);
      }
      // Every trace row is an ordinary evaluation of its x.
      ASSERT_GT(trace.size(), 1U);
      std::vector<double> f(p.info().objective_count()), e(p.info().extra_count());
      for (std::size_t row = 0; row < trace.size(); row += std::max<std::size_t>(1, trace.size() / 5)) {
        const Outcome o = p.evaluate(trace.x_row(row), f, e);
        EXPECT_EQ(o.violation, trace.violation[row]);
        if (!std::isnan(f[0])) {
          EXPECT_EQ(f[0], trace.f_row(row)[0]);
        }
        EXPECT_EQ(trace.restart[row], 3);
      }
      if (std::getenv("PKMX_DEBUG_NLP")) std::printf("seed %d %s: %g -> %g, %d evals, %d rounds, %s\n", int(seed), to_string(cost), cost_value(m0, cost), r.cost, r.evaluations, r.rounds, r.message.c_str());
      if (cost == OnlineCost::peak_torque) {
        EXPECT_TRUE(r.improved) << "seed " << seed;
        if (sc.active.size() > 1) {
          EXPECT_LT(r.cost, 0.95 * cost_value(m0, cost)) << "seed " << seed;
        }
      }
    }
  }
}

// A stop requested during SLSQP (a signal) ends the solve where it is, without an exception
// out of solve_nlp (it used to escape from the result's final evaluation: exit 1 instead of
// 143), and the best point judged so far comes back; the progress callback sees every ordinary
// evaluation with the best feasible cost so far, never rising.
TEST(OnlineNlp, AStopEndsTheSolveWithoutAnErrorAndProgressSeesEveryEvaluation) {
  const Scenario sc(1);
  const OnlineProblem p(sc.design, sc.mode, sc.traj, sc.active, sc.limits, sc.settings);
  const std::vector<double> x0 = p.start();
  const double start = cost_value(p.metrics(x0), OnlineCost::peak_torque);
  for (const int stop_after : {1, 5, 20}) {
    OnlineNlpSettings ns;
    int polled = 0;
    ns.nlp.stop = [&] { return ++polled > stop_after; };
    std::vector<double> seen;
    ns.progress = [&](double best) { seen.push_back(best); };
    OnlineNlpResult r;
    ASSERT_NO_THROW(r = solve_online_nlp(p, x0, ns)) << stop_after;
    EXPECT_EQ(r.message, "forced_stop") << stop_after;
    EXPECT_LE(r.cost, start);
    EXPECT_EQ(cost_value(p.metrics(r.x), OnlineCost::peak_torque), r.cost);
    ASSERT_EQ(static_cast<int>(seen.size()), r.value_evaluations);
    EXPECT_EQ(seen.front(), start);
    for (std::size_t i = 1; i < seen.size(); ++i) EXPECT_LE(seen[i], seen[i - 1]);
    EXPECT_EQ(seen.back(), r.cost);
  }
}

// The focus (each round's rows narrowed to those whose linearisation can reach active in its
// trust region) is a saving, not a judge: narrowed far too much (the reach a twentieth of the
// region's), the rounds' results break rows left out, those rows join, and what the solve
// returns is still feasible by the ordinary evaluation and no worse than its start; with no
// focus at all (every screened row) likewise.
TEST(OnlineNlp, ARoundsFocusNarrowedTooFarIsCaughtByTheFullCheck) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const Scenario sc(seed);
    OnlineSettings settings = sc.settings;
    settings.costs = {OnlineCost::peak_torque};
    const OnlineProblem p(sc.design, sc.mode, sc.traj, sc.active, sc.limits, settings);
    const std::vector<double> x0 = p.start();
    const double start = cost_value(p.metrics(x0), OnlineCost::peak_torque);
    for (const std::optional<double> slack : {std::optional<double>(-0.95), std::optional<double>() /* no focus */,
                                              std::optional<double>(0.25) /* the default */}) {
      OnlineNlpSettings ns;
      ns.nlp.max_evaluations = 60;
      ns.focus_slack = slack;
      const OnlineNlpResult r = solve_online_nlp(p, x0, ns);
      ASSERT_TRUE(r.feasible) << "seed " << seed << " slack " << slack.value_or(-1.0);
      const OnlineMetrics m = p.metrics(r.x);
      EXPECT_TRUE(m.feasible()) << "seed " << seed << " slack " << slack.value_or(-1.0);
      EXPECT_EQ(cost_value(m, OnlineCost::peak_torque), r.cost);
      EXPECT_LE(r.cost, start);
      EXPECT_TRUE(r.improved) << "seed " << seed << " slack " << slack.value_or(-1.0);
    }
  }
}

// Fine paths (many control values, each moving only the samples under its short support) gain
// about what coarse ones gain from the same start: the rows far from active are still watched on a sparse grid,
// so no control value is free to wreck a part of the motion the round does not see (with 24
// values per axis the rounds used to end at the start).
TEST(OnlineNlp, FinePathsGainAtLeastWhatCoarseOnesGain) {
  for (const std::uint64_t seed : {4ULL}) {
    Scenario sc(seed);
    ASSERT_EQ(sc.active.size(), 3U);
    sc.traj = sample_line(sc.traj.p.front(), sc.traj.p.back(), TimeScaling(Profile::quintic),
                          SegmentTiming{0.5, std::nullopt, std::nullopt}, 400.0);  // 201 samples: 8 per knot span at 24 values
    double coarse = 0.0;
    for (const int knots : {8, 24}) {
      OnlineSettings settings = sc.settings;
      settings.knots = knots;
      const OnlineProblem p(sc.design, sc.mode, sc.traj, sc.active, sc.limits, settings);
      const double start = cost_value(p.metrics(p.start()), OnlineCost::peak_torque);
      OnlineNlpSettings ns;
      ns.nlp.max_evaluations = 60;
      ns.rounds = 4;
      const OnlineNlpResult r = solve_online_nlp(p, p.start(), ns, nullptr, 0);
      ASSERT_TRUE(r.feasible);
      EXPECT_TRUE(p.metrics(r.x).feasible());
      const double gain = 1.0 - r.cost / start;
      if (std::getenv("PKMX_DEBUG_NLP")) std::printf("seed %d knots %d: %g -> %g (%.2f %%)\n", int(seed), knots, start, r.cost, 100 * gain);
      if (knots == 8) {
        coarse = gain;
        EXPECT_GT(gain, 0.05);
      } else {
        EXPECT_GE(gain, 0.7 * coarse) << "seed " << seed;
      }
    }
  }
}

// A problem whose knot intervals hold fewer than 6 samples is refused (its path would be free
// between them): 24 values on the scenario's 101 samples (4.3 steps an interval), not 12 (9).
TEST(OnlineNlp, AProblemWithTooFewSamplesPerKnotIntervalIsRefused) {
  const Scenario sc(4);
  ASSERT_EQ(sc.traj.size(), 101U);
  OnlineSettings settings = sc.settings;
  settings.knots = 24;
  EXPECT_THROW(OnlineProblem(sc.design, sc.mode, sc.traj, sc.active, sc.limits, settings), std::invalid_argument);
  settings.knots = 12;
  EXPECT_NO_THROW(OnlineProblem(sc.design, sc.mode, sc.traj, sc.active, sc.limits, settings));
}

TEST(OnlineNlp, AnEpsilonBoundHolds) {
  const Scenario sc(1);
  OnlineSettings settings = sc.settings;
  settings.costs = {OnlineCost::peak_torque, OnlineCost::peak_axis_acceleration};
  const OnlineProblem p(sc.design, sc.mode, sc.traj, sc.active, sc.limits, settings);
  OnlineNlpSettings ns;
  ns.nlp.max_evaluations = 60;
  ns.bound = std::make_pair(OnlineCost::peak_axis_acceleration, 2.0);
  const OnlineNlpResult r = solve_online_nlp(p, p.start(), ns);
  ASSERT_TRUE(r.feasible);
  const OnlineMetrics m = p.metrics(r.x);
  EXPECT_LE(m.peak_axis_acceleration, 2.0);
  EXPECT_LE(m.design.peak_torque, p.metrics(p.start()).design.peak_torque);
}

}  // namespace
}  // namespace pkmx::opt
