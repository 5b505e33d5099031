#include <gtest/gtest.h>

#include <oneapi/tbb/global_control.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <numeric>

#include "engine/explore.hpp"
#include "optimise/design_problem.hpp"
#include "optimise/driver.hpp"

namespace pkmx::opt {
namespace {

// f = (x - 0.3)^2 + (y + 0.2)^2, optionally subject to x + y >= 0.5 (optimum (0.5, 0), f = 0.08).
class Sphere : public Problem {
 public:
  explicit Sphere(bool constrained) : constrained_(constrained) {
    info_.variables = {"x", "y"};
    info_.lower = {-1.0, -1.0};
    info_.upper = {1.0, 1.0};
    info_.objectives = {"f"};
    info_.maximise = {false};
    info_.extras = {"sum"};
  }
  const ProblemInfo& info() const override { return info_; }
  Outcome evaluate(std::span<const double> x, std::span<double> f, std::span<double> extra) const override {
    f[0] = (x[0] - 0.3) * (x[0] - 0.3) + (x[1] + 0.2) * (x[1] + 0.2);
    extra[0] = x[0] + x[1];
    const double v = constrained_ ? std::max(0.0, 0.5 - x[0] - x[1]) : 0.0;
    return {v, v > 0.0 ? 1 : 0};
  }

 private:
  ProblemInfo info_;
  bool constrained_;
};

bool same_trace(const Trace& a, const Trace& b) {
  auto eq = [](const auto& u, const auto& v) {
    return u.size() == v.size() && (u.empty() || std::memcmp(u.data(), v.data(), u.size() * sizeof(u[0])) == 0);
  };
  return eq(a.x, b.x) && eq(a.f, b.f) && eq(a.extra, b.extra) && eq(a.violation, b.violation) && eq(a.status, b.status) &&
         eq(a.generation, b.generation) && eq(a.restart, b.restart);
}

void expect_in_bounds(const ProblemInfo& info, const Trace& t) {
  for (std::size_t r = 0; r < t.size(); ++r)
    for (std::size_t i = 0; i < t.dimension; ++i) {
      ASSERT_GE(t.x_row(r)[i], info.lower[i]) << "row " << r;
      ASSERT_LE(t.x_row(r)[i], info.upper[i]) << "row " << r;
    }
}

TEST(OptimiseDriver, EverySingleObjectiveAlgorithmFindsTheSphereMinimum) {
  const Sphere sphere(false);
  for (const auto algo : {OptimiseAlgorithm::cmaes, OptimiseAlgorithm::xnes, OptimiseAlgorithm::sade,
                          OptimiseAlgorithm::pso, OptimiseAlgorithm::nelder_mead}) {
    DriverSettings s;
    s.algorithm = algo;
    s.population = 16;
    s.generations = 300;
    s.seed = 7;
    s.ftol = 1e-14;
    s.xtol = 1e-8;
    const RunResult r = optimise(sphere, s);
    ASSERT_NE(r.best, npos) << to_string(algo);
    const auto x = r.trace.x_row(r.best);
    EXPECT_NEAR(x[0], 0.3, 1e-3) << to_string(algo);
    EXPECT_NEAR(x[1], -0.2, 1e-3) << to_string(algo);
    EXPECT_LT(r.trace.f_row(r.best)[0], 1e-6) << to_string(algo);
    expect_in_bounds(sphere.info(), r.trace);
    EXPECT_EQ(r.restarts.at(0).evaluations, r.trace.size());
  }
}

TEST(OptimiseDriver, ConstrainedOptimumIsFeasibleAndOnTheBoundary) {
  const Sphere sphere(true);
  DriverSettings s;
  s.population = 16;
  s.generations = 400;
  s.seed = 3;
  const RunResult r = optimise(sphere, s);
  ASSERT_NE(r.best, npos);
  EXPECT_EQ(r.trace.violation[r.best], 0.0);
  EXPECT_NEAR(r.trace.f_row(r.best)[0], 0.08, 2e-3);
  // Every infeasible row ranks behind every feasible one.
  for (std::size_t k = 0; k < r.trace.size(); ++k)
    if (!usable(r.trace, k)) {
      EXPECT_TRUE(better_row(sphere.info(), r.trace, r.best, k));
    }
}

TEST(OptimiseDriver, InitialIndividualsAreEvaluatedFirstAndTheResultIsNeverWorse) {
  const Sphere sphere(false);
  DriverSettings s;
  s.population = 8;
  s.generations = 3;
  s.initial = {{0.31, -0.19}, {5.0, -5.0}};  // the second is clipped into the bounds
  const RunResult r = optimise(sphere, s);
  EXPECT_EQ(r.trace.x_row(0)[0], 0.31);
  EXPECT_EQ(r.trace.x_row(1)[0], 1.0);
  EXPECT_EQ(r.trace.x_row(1)[1], -1.0);
  ASSERT_NE(r.best, npos);
  EXPECT_LE(r.trace.f_row(r.best)[0], r.trace.f_row(0)[0]);
}

TEST(OptimiseDriver, ReplayedRowsRetraceTheRunWithoutEvaluating) {
  // A run's recorded rows (DriverSettings::record), a prefix of them replayed into a second run
  // (DriverSettings::replay, what --resume does): the same trace bit for bit, and the problem
  // evaluated only for the rows beyond the prefix.
  struct Counting : Sphere {
    Counting() : Sphere(true) {}
    mutable std::atomic<int> calls{0};
    Outcome evaluate(std::span<const double> x, std::span<double> f, std::span<double> extra) const override {
      ++calls;
      return Sphere::evaluate(x, f, extra);
    }
  };
  for (const OptimiseAlgorithm a : {OptimiseAlgorithm::cmaes, OptimiseAlgorithm::nelder_mead}) {
    Counting p;
    DriverSettings s;
    s.algorithm = a;
    s.population = 8;
    s.generations = 12;
    s.restarts = 2;
    s.ftol = s.xtol = 0.0;
    std::mutex m;
    std::map<int, Trace> logged;
    s.record = [&](int restart, const Trace& t, std::size_t first, std::size_t n) {
      std::lock_guard lock(m);
      auto [it, fresh] = logged.try_emplace(restart, Trace(p.info()));
      (void)fresh;
      it->second.append(t.slice(first, n));
    };
    const RunResult full = optimise(p, s);
    const int all = p.calls.load();
    ASSERT_EQ(static_cast<std::size_t>(all), full.trace.size());
    ASSERT_EQ(logged.size(), 2U);
    for (const auto& [restart, t] : logged) {
      const RestartSummary& rs = full.restarts[static_cast<std::size_t>(restart)];
      EXPECT_TRUE(same_trace(t, full.trace.slice(rs.first_row, rs.evaluations))) << restart;
    }
    // Replay the first 30 rows of each restart.
    std::map<int, Trace> prefix;
    for (const auto& [restart, t] : logged) prefix.emplace(restart, t.slice(0, 30));
    DriverSettings r = s;
    r.record = nullptr;
    r.replay = [&](int restart, const ProblemInfo&) -> const Trace* { return &prefix.at(restart); };
    p.calls = 0;
    const RunResult again = optimise(p, r);
    EXPECT_TRUE(same_trace(again.trace, full.trace)) << to_string(a);
    EXPECT_EQ(again.best, full.best);
    EXPECT_EQ(p.calls.load(), all - 60) << to_string(a);
    // A logged row whose point differs ends the replay there: evaluated, the result unchanged.
    prefix.at(0).x[5 * 2] += 1e-3;
    p.calls = 0;
    const RunResult third = optimise(p, r);
    EXPECT_TRUE(same_trace(third.trace, full.trace));
    EXPECT_EQ(p.calls.load(), all - 30 - 5);
  }
}

TEST(OptimiseDriver, NoFeasiblePointMeansNoOptimum) {
  class Never : public Sphere {
   public:
    Never() : Sphere(false) {}
    Outcome evaluate(std::span<const double> x, std::span<double> f, std::span<double> e) const override {
      Sphere::evaluate(x, f, e);
      return {1.0 + x[0] * x[0], 3};
    }
  } never;
  DriverSettings s;
  s.population = 8;
  s.generations = 5;
  const RunResult r = optimise(never, s);
  EXPECT_EQ(r.best, npos);
  EXPECT_GT(r.trace.size(), 0u);
}

TEST(OptimiseDriver, BadSettingsAreRefused) {
  const Sphere sphere(false);
  DriverSettings s;
  s.population = 2;
  EXPECT_THROW(optimise(sphere, s), std::invalid_argument);
  s.population = 8;
  s.algorithm = OptimiseAlgorithm::nsga2;
  EXPECT_THROW(optimise(sphere, s), std::invalid_argument);  // one objective
}

// ---- the design problem ----------------------------------------------------------------------

const char* kJob = R"(
[design]
base = [[0.0, 1.33], [1.15, -0.67], [-1.15, -0.67]]
rail = [[-1.0, 0.0], [0.5, 0.8660254037844386], [0.5, -0.8660254037844386]]
stroke = 1.0
crank_length = 1.0
coupler_length = 1.0
mode = "all"

[design.platform]
radius = 0.2
mass = 0.4
inertia = 0.008

[design.crank]
mass = 0.4

[design.coupler]
mass = 0.4

[[trajectory]]
name = "line"
start = [-0.2, -0.2, 0.0]
end = [0.2, 0.2, 0.735]
peak_linear_acceleration = 4.0
peak_angular_acceleration = 5.2
rate = 200

[[study]]
name = "one"
active = [1]
offsets = { min = -0.5, max = 0.5, step = 0.1 }
[study.limits]
min_type1_margin = 0.05
min_type2_margin = 0.05
[study.optimise]
variables = ["offsets"]
algorithm = "cmaes"
population = 8
generations = 80
seed = 11

[[study]]
name = "three"
active = [1, 2, 3]
offsets = { min = -0.5, max = 0.5, step = 0.25 }
[study.limits]
min_type1_margin = 0.05
min_type2_margin = 0.05
[study.optimise]
variables = ["offsets", "crank_length"]
crank_length = { min = 0.9, max = 1.1 }
algorithm = "pso"
population = 8
generations = 4
restarts = 3
seed = 5

[[study]]
name = "front"
active = [1, 2]
offsets = { min = -0.5, max = 0.5, step = 0.5 }
[study.limits]
min_type1_margin = 0.05
min_type2_margin = 0.05
[study.optimise]
variables = ["offsets"]
objectives = ["peak_torque", "min_type2_margin"]
algorithm = "nsga2"
population = 16
generations = 6

[[study]]
name = "impossible"
active = [1]
offsets = { min = -0.5, max = 0.5, step = 0.5 }
[study.limits]
max_torque = 0.001
[study.optimise]
variables = ["offsets"]
population = 8
generations = 3
)";

struct Fixture {
  Job job = parse_job(kJob, "test.toml");
  std::vector<SampledTrajectory> trajectories = sample_trajectories(job);
};

DriverSettings settings_of(const OptimiseSpec& o) {
  DriverSettings s;
  s.algorithm = o.algorithm;
  s.population = o.population;
  s.generations = o.generations;
  s.budget = o.budget;
  s.seed = o.seed;
  s.restarts = o.restarts;
  s.ftol = o.ftol;
  s.xtol = o.xtol;
  return s;
}

TEST(DesignProblem, FindsTheOptimumOfADenseGrid) {
  Fixture f;
  const DesignProblem problem(f.job, 0, f.trajectories);
  ASSERT_EQ(problem.info().dimension(), 1u);
  // The independent answer: a 0.001 m grid over the bounds, then a 2e-6 m grid around its best (the optimiser stops at 1e-7 m).
  std::vector<double> coarse;
  for (int k = 0; k <= 1000; ++k) coarse.push_back(-0.5 + 0.001 * k);
  const Trace dense = evaluate_points(problem, coarse);
  const std::size_t b = best_row(problem.info(), dense);
  ASSERT_TRUE(usable(dense, b));
  std::vector<double> fine;
  for (int k = -300; k <= 300; ++k) fine.push_back(std::clamp(coarse[b] + 2e-6 * k, -0.5, 0.5));
  const Trace finer = evaluate_points(problem, fine);
  const std::size_t fb = best_row(problem.info(), finer);
  const double f_ref = finer.f_row(fb)[0], x_ref = finer.x_row(fb)[0];

  const RunResult r = optimise(problem, settings_of(problem.spec()));
  ASSERT_NE(r.best, npos);
  EXPECT_LE(r.trace.f_row(r.best)[0], f_ref + 1e-6 * f_ref);
  EXPECT_NEAR(r.trace.x_row(r.best)[0], x_ref, 1e-3);
  // The stored objective is the design's peak torque, re-evaluated from x.
  EXPECT_EQ(problem.metrics(r.trace.x_row(r.best)).peak_torque, r.trace.f_row(r.best)[0]);
}

TEST(DesignProblem, GridStartIsNeverBeaten) {
  Fixture f;
  const DesignProblem problem(f.job, 1, f.trajectories);
  std::vector<std::uint64_t> indices;
  const std::vector<double> grid = problem.grid_points(&indices);
  EXPECT_EQ(indices.size(), 125u);  // 5^3 offsets at the design's crank length
  const Trace g = evaluate_points(problem, grid);
  const auto seeds = best_rows(problem.info(), g, 2);
  ASSERT_EQ(seeds.size(), 2u);
  // The grid rows agree with the engine's own evaluation of those design points.
  const StudyPlan plan(f.job, 1);
  const DesignMetrics engine = evaluate_design_direct(plan.design(plan.decode(indices[seeds[0]])), f.trajectories[0],
                                                      plan.spec().modes, plan.spec().limits);
  EXPECT_EQ(engine.peak_torque, g.f_row(seeds[0])[0]);
  DriverSettings s = settings_of(problem.spec());
  for (const std::size_t row : seeds) s.initial.emplace_back(g.x_row(row).begin(), g.x_row(row).end());
  const RunResult r = optimise(problem, s);
  ASSERT_NE(r.best, npos);
  EXPECT_LE(r.trace.f_row(r.best)[0], g.f_row(seeds[0])[0]);
  expect_in_bounds(problem.info(), r.trace);
}

TEST(DesignProblem, SameTraceForOneAndTwoThreads) {
  Fixture f;
  const DesignProblem problem(f.job, 1, f.trajectories);
  const DriverSettings s = settings_of(problem.spec());
  RunResult one, two;
  {
    oneapi::tbb::global_control c(oneapi::tbb::global_control::max_allowed_parallelism, 1);
    one = optimise(problem, s);
  }
  {
    oneapi::tbb::global_control c(oneapi::tbb::global_control::max_allowed_parallelism, 2);
    two = optimise(problem, s);
  }
  EXPECT_TRUE(same_trace(one.trace, two.trace));
  EXPECT_EQ(one.best, two.best);
}

TEST(DesignProblem, RestartsRunSeparatelyEqualOneRun) {
  Fixture f;
  const DesignProblem problem(f.job, 1, f.trajectories);
  const DriverSettings all = settings_of(problem.spec());
  const RunResult together = optimise(problem, all);
  RunResult merged;
  merged.trace = Trace(problem.info());
  for (int k = 0; k < all.restarts; ++k) {
    DriverSettings s = all;
    s.first_restart = k;
    s.restarts = 1;
    const RunResult part = optimise(problem, s);
    EXPECT_EQ(part.restarts.at(0).seed, derive_seed(all.seed, k));
    merged.trace.append(part.trace);
  }
  select_results(problem.info(), merged);
  EXPECT_TRUE(same_trace(together.trace, merged.trace));
  EXPECT_EQ(together.best, merged.best);
  EXPECT_EQ(together.restarts.size(), 3u);
}

TEST(DesignProblem, FrontMembersAreNonDominatedAndReproducible) {
  Fixture f;
  const DesignProblem problem(f.job, 2, f.trajectories);
  const RunResult r = optimise(problem, settings_of(problem.spec()));
  ASSERT_FALSE(r.front.empty());
  std::vector<double> objectives(2), extras(problem.info().extra_count());
  for (const std::size_t m : r.front) {
    ASSERT_TRUE(usable(r.trace, m));
    for (std::size_t k = 0; k < r.trace.size(); ++k) EXPECT_FALSE(dominates(problem.info(), r.trace, k, m));
    const Outcome o = problem.evaluate(r.trace.x_row(m), objectives, extras);
    EXPECT_EQ(o.violation, 0.0);
    EXPECT_EQ(objectives[0], r.trace.f_row(m)[0]);
    EXPECT_EQ(objectives[1], r.trace.f_row(m)[1]);
  }
  // Margins are maximised: the front's best margin is the trace's best usable margin.
  double best_margin = 0.0, front_margin = 0.0;
  for (std::size_t k = 0; k < r.trace.size(); ++k)
    if (usable(r.trace, k)) best_margin = std::max(best_margin, r.trace.f_row(k)[1]);
  for (const std::size_t m : r.front) front_margin = std::max(front_margin, r.trace.f_row(m)[1]);
  EXPECT_EQ(best_margin, front_margin);
}

TEST(DesignProblem, InfeasibleStudyHasNoOptimum) {
  Fixture f;
  const DesignProblem problem(f.job, 3, f.trajectories);
  const RunResult r = optimise(problem, settings_of(problem.spec()));
  EXPECT_EQ(r.best, npos);
  for (std::size_t k = 0; k < r.trace.size(); ++k) {
    EXPECT_GT(r.trace.violation[k], 0.0);
    EXPECT_NE(r.trace.status[k], 0);
  }
}

TEST(DesignProblem, ViolationRanksStatusesLikeTheEngine) {
  StudyLimits limits;
  limits.min_type1_margin = 0.05;
  limits.min_type2_margin = 0.05;
  limits.max_torque = 10.0;
  DesignMetrics torque, type2, unreachable;
  torque.status = DesignStatus::torque_limit;
  torque.peak_torque = 1000.0;
  type2.status = DesignStatus::type2;
  type2.min_type2_margin = 0.049;
  unreachable.status = DesignStatus::unreachable;
  unreachable.fail_sample = 99;
  EXPECT_LT(design_violation(torque, limits, 100), design_violation(type2, limits, 100));
  EXPECT_LT(design_violation(type2, limits, 100), design_violation(unreachable, limits, 100));
  EXPECT_GT(design_violation(unreachable, limits, 100), 4.0);
  DesignMetrics ok;
  ok.status = DesignStatus::feasible;
  EXPECT_EQ(design_violation(ok, limits, 100), 0.0);
}

}  // namespace
}  // namespace pkmx::opt
