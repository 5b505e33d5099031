#include <gtest/gtest.h>

#include <hwy/targets.h>
#include <oneapi/tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <set>

#include "../core/test_designs.hpp"
#include "../support/dispatch_targets.hpp"
#include "../support/route_bits.hpp"
#include "core/evaluate.hpp"
#include "engine/evaluate_kernel.hpp"
#include "engine/explore.hpp"
#include "job/job.hpp"

namespace pkmx {
namespace {

// The paper-like machine with a short line trajectory and a study sweeping all three axes.
Job small_job(int n_offsets = 5, bool all_modes = true) {
  Job job;
  job.file = "test.toml";
  job.design = test::paper_like_design();
  job.platform.angles_deg = {90, 210, 330};
  job.crank_bar_inertia = {false, false, false};
  job.coupler_bar_inertia = {false, false, false};
  TrajectorySpec line;
  line.name = "line";
  line.waypoints = {Pose(-0.12, -0.08, 0.0), Pose(0.12, 0.1, 0.3)};
  line.timings = {SegmentTiming{0.5, std::nullopt, std::nullopt}};
  line.rate = 200;
  job.trajectories.push_back(line);
  StudySpec s;
  s.name = "three";
  s.active = {0, 1, 2};
  for (int i = 0; i < 3; ++i) {
    Grid g;
    for (int k = 0; k < n_offsets; ++k) g.push_back(-0.4 + 0.8 * k / (n_offsets - 1));
    s.offsets[static_cast<std::size_t>(i)] = g;
    s.crank_length[static_cast<std::size_t>(i)] = {job.design.legs[static_cast<std::size_t>(i)].crank_length};
    s.coupler_length[static_cast<std::size_t>(i)] = {job.design.legs[static_cast<std::size_t>(i)].coupler_length};
  }
  s.crank_shared = s.coupler_shared = false;
  if (all_modes) {
    const auto m = all_working_modes();
    s.modes.assign(m.begin(), m.end());
  } else {
    s.modes = {WorkingMode{7}};
  }
  s.trajectories = {0};
  s.limits.min_type1_margin = 0.02;
  s.limits.min_type2_margin = 0.01;
  s.limits.max_torque = 50.0;
  job.studies.push_back(s);
  job.output.best_k = 3;
  job.output.torque_series = true;
  return job;
}

// Collects everything in memory.
class MemorySink : public ResultSink {
 public:
  void begin(const Job&, const std::vector<StudyPlan>&, const std::vector<SampledTrajectory>&) override {}
  void write(const ResultBlock& b) override {
    if (next_.count(b.study)) EXPECT_EQ(b.begin, next_[b.study]) << "blocks must arrive in index order";
    next_[b.study] = b.begin + b.points.size();
    for (std::size_t j = 0; j < b.points.size(); ++j) {
      points.push_back(b.points[j]);
      metrics.push_back(b.metrics[j]);
    }
  }
  void end_study(const StudyPlan&, const StudyEnd& end) override {
    best = end.best;
    selected = end.selected;
    feasible = end.feasible;
  }
  void finish() override { finished = true; }
  std::vector<DesignPoint> points;
  std::vector<DesignMetrics> metrics;
  std::vector<BestDesign> best, selected;
  std::uint64_t feasible = 0;
  bool finished = false;
  std::map<int, std::uint64_t> next_;
};

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_identical(const DesignMetrics& a, const DesignMetrics& b, std::uint64_t i) {
  EXPECT_EQ(a.status, b.status) << i;
  EXPECT_EQ(a.mode, b.mode) << i;
  EXPECT_EQ(a.fail_sample, b.fail_sample) << i;
  EXPECT_EQ(a.peak_sample, b.peak_sample) << i;
  EXPECT_TRUE(same_bits(a.peak_torque, b.peak_torque)) << i;
  EXPECT_TRUE(same_bits(a.min_type2_margin, b.min_type2_margin)) << i;
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(same_bits(a.rms_torque[static_cast<std::size_t>(k)], b.rms_torque[static_cast<std::size_t>(k)]));
}

TEST(Sweep, EnumerationOrderIsMixedRadixWithOffsetThreeFastest) {
  Job job = small_job(3);
  job.studies[0].offsets[1] = {-0.1, 0.2};
  job.studies[0].crank_length = {Grid{0.9, 1.0}, Grid{0.9, 1.0}, Grid{0.9, 1.0}};
  job.studies[0].crank_shared = true;
  const StudyPlan plan(job, 0);
  EXPECT_EQ(plan.count(), 2u * 3u * 2u * 3u);
  EXPECT_EQ(plan.inner_count(), 18u);
  EXPECT_EQ(plan.outer_count(), 2u);
  std::set<std::array<double, 4>> seen;
  for (std::uint64_t i = 0; i < plan.count(); ++i) {
    const DesignPoint p = plan.decode(i);
    EXPECT_EQ(p.index, i);
    const std::uint64_t k3 = i % 3, k2 = (i / 3) % 2, k1 = (i / 6) % 3, c = i / 18;
    EXPECT_EQ(p.offset_index[2], k3);
    EXPECT_EQ(p.offset_index[1], k2);
    EXPECT_EQ(p.offset_index[0], k1);
    EXPECT_EQ(p.offset[1], job.studies[0].offsets[1][k2]);
    EXPECT_EQ(p.crank_length[0], c == 0 ? 0.9 : 1.0);
    EXPECT_EQ(p.crank_length[2], p.crank_length[0]) << "a shared grid moves all legs together";
    seen.insert({p.offset[0], p.offset[1], p.offset[2], p.crank_length[0]});
  }
  EXPECT_EQ(seen.size(), plan.count()) << "every point distinct";
}

TEST(Sweep, ShardRangesCoverWithoutOverlap) {
  for (std::uint64_t count : {0u, 1u, 7u, 100u, 1331u}) {
    for (std::uint64_t n : {1u, 2u, 3u, 8u, 13u, 2000u}) {
      std::uint64_t expect = 0, largest = 0, smallest = count;
      for (std::uint64_t k = 0; k < n; ++k) {
        const IndexRange r = shard_range(count, k, n);
        EXPECT_EQ(r.begin, expect);
        expect = r.end;
        largest = std::max(largest, r.size());
        smallest = std::min(smallest, r.size());
      }
      EXPECT_EQ(expect, count);
      EXPECT_LE(largest - smallest, 1u);
    }
  }
}

TEST(Evaluate, SeparatedRouteEqualsPerPoseRouteForEveryDesignAndMode) {
  const Job job = small_job(4);
  const StudyPlan plan(job, 0);
  const SampledTrajectory traj = sample_trajectories(job)[0];
  const StudySpec& spec = job.studies[0];
  const LegTables tables(plan.design(plan.decode(0)), spec.offsets, traj, spec.modes, spec.limits, false);
  std::map<DesignStatus, int> statuses;
  for (std::uint64_t i = 0; i < plan.count(); ++i) {
    const DesignPoint p = plan.decode(i);
    const Design d = plan.design(p);
    for (const WorkingMode m : spec.modes) {
      const DesignMetrics a = evaluate_mode_direct(d, traj, m, spec.limits);
      const DesignMetrics b = evaluate_mode_separated(tables, p.offset_index, m, spec.limits);
      ++statuses[a.status];
      ASSERT_EQ(a.status, b.status) << i << " " << m.to_string();
      EXPECT_EQ(a.fail_sample, b.fail_sample) << i << " " << m.to_string();
      EXPECT_EQ(std::isnan(a.peak_torque), std::isnan(b.peak_torque));
      if (!std::isnan(a.peak_torque)) {
        // Same formulas, same summation order: equal to the last bits, but allow rounding in the
        // normalised Type II rows.
        EXPECT_NEAR(a.peak_torque, b.peak_torque, 1e-12 * a.peak_torque) << i;
        EXPECT_EQ(a.peak_sample, b.peak_sample);
        for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(a.rms_torque[k], b.rms_torque[k], 1e-12 * (1 + a.rms_torque[k]));
        EXPECT_NEAR(a.min_type2_margin, b.min_type2_margin, 1e-12);
      }
      if (!std::isnan(a.min_type1_margin)) {
        EXPECT_NEAR(a.min_type1_margin, b.min_type1_margin, 1e-12);
      }
    }
  }
  // The grid is chosen to exercise several outcomes, not only feasible designs.
  EXPECT_GE(statuses.size(), 3u);
}

TEST(Evaluate, TiledEvaluationEqualsOneDesignAtATime) {
  const Job job = small_job(5);
  const StudyPlan plan(job, 0);
  const SampledTrajectory traj = sample_trajectories(job)[0];
  const StudySpec& spec = job.studies[0];
  const LegTables tables(plan.design(plan.decode(0)), spec.offsets, traj, spec.modes, spec.limits, false);
  std::vector<std::array<std::uint32_t, 3>> index;
  for (std::uint64_t i = 0; i < plan.count(); ++i) index.push_back(plan.decode(i).offset_index);
  std::vector<DesignMetrics> tiled(index.size());
  evaluate_designs_separated(tables, index, spec.modes, spec.limits, tiled);
  for (std::size_t i = 0; i < index.size(); ++i) {
    const DesignMetrics one = evaluate_design_separated(tables, index[i], spec.modes, spec.limits);
    expect_identical(tiled[i], one, i);
    EXPECT_EQ(tiled[i].feasible_modes, one.feasible_modes);
  }
}

TEST(Evaluate, OneDesignStudyEqualsCoreEvaluationAtEverySample) {
  const Job job = small_job(2, false);
  const StudyPlan plan(job, 0);
  const SampledTrajectory traj = sample_trajectories(job)[0];
  const DesignPoint p = plan.decode(0);
  const Design d = plan.design(p);
  TorqueSeries series;
  const DesignMetrics m = evaluate_mode_direct(d, traj, WorkingMode{7}, job.studies[0].limits, &series);
  ASSERT_EQ(series.tau.size(), traj.size()) << to_string(m.status);
  double peak = 0, sq0 = 0;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const PoseEvaluation ev = evaluate_pose(d, traj.p[k], traj.pdot[k], traj.pddot[k], WorkingMode{7});
    ASSERT_TRUE(ev.ok());
    EXPECT_EQ(series.tau[k], ev.tau);
    peak = std::max(peak, ev.tau.cwiseAbs().maxCoeff());
    sq0 += ev.tau(0) * ev.tau(0);
  }
  EXPECT_EQ(m.peak_torque, peak);
  EXPECT_NEAR(m.rms_torque[0], std::sqrt(sq0 / traj.size()), 1e-15 * peak);
}

// Every field of the stored per-design metrics, to the bit (route_bits.hpp: under PKMX_NATIVE,
// to its tolerance).
void expect_every_field_identical(const DesignMetrics& a, const DesignMetrics& b, const std::string& where) {
  EXPECT_EQ(a.status, b.status) << where;
  EXPECT_EQ(a.mode, b.mode) << where;
  EXPECT_EQ(a.fail_sample, b.fail_sample) << where;
  EXPECT_EQ(a.peak_sample, b.peak_sample) << where;
  EXPECT_EQ(a.peak_motor, b.peak_motor) << where;
  EXPECT_TRUE(test::same_route_value(a.peak_torque, b.peak_torque)) << where;
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_TRUE(test::same_route_value(a.peak_torque_motor[k], b.peak_torque_motor[k])) << where;
    EXPECT_TRUE(test::same_route_value(a.rms_torque[k], b.rms_torque[k])) << where;
  }
  EXPECT_TRUE(test::same_route_value(a.min_type1_margin, b.min_type1_margin)) << where;
  EXPECT_TRUE(test::same_route_value(a.min_type2_margin, b.min_type2_margin)) << where;
  EXPECT_EQ(a.feasible_modes, b.feasible_modes) << where;
}

// Bounded mode evaluation (the default) against every mode in full, on every design of every
// study of the job: identical metrics, hence the same best designs and peak torques. Returns
// how many designs had at least one feasible mode and how many had none.
std::pair<std::uint64_t, std::uint64_t> compare_bounded_with_full(const Job& job) {
  const std::vector<SampledTrajectory> trajs = sample_trajectories(job);
  std::uint64_t some = 0, none = 0;
  for (int s = 0; s < static_cast<int>(job.studies.size()); ++s) {
    const StudyPlan plan(job, s);
    const StudySpec& spec = plan.spec();
    double best_full = std::numeric_limits<double>::infinity(), best_bounded = best_full;
    std::uint64_t best_full_index = 0, best_bounded_index = 0;
    for (std::uint64_t o = 0; o < plan.outer_count(); ++o) {
      const DesignPoint p0 = plan.decode_outer(o);
      const LegTables tables(plan.design(p0), spec.offsets, trajs[static_cast<std::size_t>(p0.trajectory)], spec.modes,
                             spec.limits, false);
      std::vector<std::array<std::uint32_t, 3>> index;
      for (std::uint64_t i = 0; i < plan.inner_count(); ++i) index.push_back(plan.decode(o * plan.inner_count() + i).offset_index);
      std::vector<DesignMetrics> bounded(index.size()), full(index.size());
      evaluate_designs_separated(tables, index, spec.modes, spec.limits, bounded, true);
      evaluate_designs_separated(tables, index, spec.modes, spec.limits, full, false);
      for (std::size_t i = 0; i < index.size(); ++i) {
        const std::string where = spec.name + " design " + std::to_string(o * plan.inner_count() + i);
        expect_every_field_identical(bounded[i], full[i], where);
        // And the one-design-at-a-time reference.
        expect_every_field_identical(bounded[i], evaluate_design_separated(tables, index[i], spec.modes, spec.limits),
                                     where);
        (full[i].feasible_modes > 0 ? some : none) += 1;
        const std::uint64_t at = o * plan.inner_count() + i;
        if (full[i].feasible() && full[i].peak_torque < best_full) best_full = full[i].peak_torque, best_full_index = at;
        if (bounded[i].feasible() && bounded[i].peak_torque < best_bounded)
          best_bounded = bounded[i].peak_torque, best_bounded_index = at;
      }
    }
    EXPECT_EQ(best_full_index, best_bounded_index) << spec.name;
    EXPECT_TRUE(same_bits(best_full, best_bounded)) << spec.name;
  }
  return {some, none};
}

TEST(Evaluate, BoundedModesEqualFullEvaluationOnThePaperJob) {
  const Job job = load_job(std::string(PKMX_SOURCE_DIR) + "/jobs/cobem2013.toml");
  ASSERT_EQ(job.studies.back().modes.size(), 8u);
  const auto [some, none] = compare_bounded_with_full(job);
  EXPECT_EQ(some + none, 1464u);
}

// The per-pose route's early stop (evaluate_design_direct) against every mode in full.
void compare_direct_with_full(const Job& job, int study, std::uint64_t stride) {
  const std::vector<SampledTrajectory> trajs = sample_trajectories(job);
  const StudyPlan plan(job, study);
  const StudySpec& spec = plan.spec();
  for (std::uint64_t i = 0; i < plan.count(); i += stride) {
    const DesignPoint p = plan.decode(i);
    const Design d = plan.design(p);
    const SampledTrajectory& traj = trajs[static_cast<std::size_t>(p.trajectory)];
    expect_every_field_identical(evaluate_design_direct(d, traj, spec.modes, spec.limits),
                                 evaluate_design_direct_full(d, traj, spec.modes, spec.limits),
                                 spec.name + " direct, design " + std::to_string(i));
  }
}

TEST(Evaluate, DirectRouteEarlyStopEqualsFullEvaluation) {
  const Job paper = load_job(std::string(PKMX_SOURCE_DIR) + "/jobs/cobem2013.toml");
  compare_direct_with_full(paper, 2, 3);  // 2(P)RRR+RRR, every third design
  Job small = small_job(4);
  small.studies[0].limits.max_torque = 8.0;
  compare_direct_with_full(small, 0, 1);
}

TEST(Evaluate, BoundedModesEqualFullEvaluationOnRandomJobs) {
  // Random lengths, offsets and limits (with and without a torque limit), so that designs with
  // several, one and no feasible modes all occur.
  std::mt19937_64 rng(20261215);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::uint64_t some = 0, none = 0;
  for (int trial = 0; trial < 6; ++trial) {
    Job job = small_job(4);
    StudySpec& s = job.studies[0];
    for (int i = 0; i < 3; ++i) {
      Grid g;
      for (int k = 0; k < 4; ++k) g.push_back(-0.5 + u(rng));
      s.offsets[static_cast<std::size_t>(i)] = g;
    }
    s.crank_length = {Grid{0.8 + 0.3 * u(rng), 0.9 + 0.3 * u(rng)}, Grid{0.85 + 0.3 * u(rng)}, Grid{0.85 + 0.3 * u(rng)}};
    s.coupler_length = {Grid{0.85 + 0.3 * u(rng)}, Grid{0.8 + 0.3 * u(rng), 0.9 + 0.3 * u(rng)}, Grid{0.85 + 0.3 * u(rng)}};
    s.limits.min_type1_margin = 0.1 * u(rng);
    s.limits.min_type2_margin = 0.1 * u(rng);
    s.limits.max_torque = trial % 2 ? std::numeric_limits<double>::infinity() : 1.0 + 20.0 * u(rng);
    // A random subset and order of the modes (at least two).
    std::vector<WorkingMode> modes(s.modes);
    std::shuffle(modes.begin(), modes.end(), rng);
    modes.resize(2 + static_cast<std::size_t>(u(rng) * 6.99));
    s.modes = modes;
    const auto [a, b] = compare_bounded_with_full(job);
    some += a;
    none += b;
    compare_direct_with_full(job, 0, 1);
  }
  EXPECT_GT(some, 0u);
  EXPECT_GT(none, 0u);
}

// The SIMD kernel (every mode in full goes through it) against the scalar one-design route, on
// every Highway target compiled in and supported by this CPU, each forced in turn. The grids and
// orders reach every way the kernel loads a leg's fields into a group of lanes: one offset for all
// lanes, consecutive offsets (also wrapping around the end of leg 3's grid), a window of offsets
// permuted (where leg 2's or leg 1's offset changes inside a group), mixed patterns (leg 3 with a
// single offset, leg 2 then the fast axis; legs 2 and 3 with one, leg 1 the only axis) and gathers
// (design points in shuffled order).
TEST(Kernel, EveryDispatchTargetGivesTheScalarRouteBits) {
  std::vector<Job> jobs{small_job(5), small_job(5, false), small_job(3, false), small_job(3), small_job(3)};
  jobs[0].studies[0].limits.max_torque = 8.0;  // some torque-limited designs too
  jobs[2].studies[0].offsets[2] = Grid{-0.3, -0.25, -0.2, -0.15, -0.1, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2};
  jobs[2].studies[0].offsets[1] = Grid{-0.3, 0.0, 0.1, 0.3};
  jobs[3].studies[0].offsets[2] = Grid{0.1};
  jobs[3].studies[0].offsets[1] = Grid{-0.3, -0.2, -0.1, 0.0, 0.1, 0.2};
  jobs[4].studies[0].offsets = {Grid{-0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4}, Grid{0.0}, Grid{0.1}};
  std::set<std::string> targets;
  std::map<DesignStatus, int> statuses;
  std::mt19937 rng(7);
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    hwy::SetSupportedTargetsForTest(target);
    const std::string name = kernel::dispatch_target_name();
    EXPECT_EQ(name, hwy::TargetName(target));
    targets.insert(name);
    for (std::size_t j = 0; j < jobs.size(); ++j) {
      const Job& job = jobs[j];
      const StudyPlan plan(job, 0);
      const StudySpec& spec = plan.spec();
      const SampledTrajectory traj = sample_trajectories(job)[0];
      const LegTables tables(plan.design(plan.decode(0)), spec.offsets, traj, spec.modes, spec.limits, false);
      std::vector<std::array<std::uint32_t, 3>> index;
      for (std::uint64_t i = 0; i < plan.count(); ++i) index.push_back(plan.decode(i).offset_index);
      for (const bool shuffled : {false, true}) {
        if (shuffled) std::shuffle(index.begin(), index.end(), rng);
        // Tiles of kernel::kTileLanes (128) designs: 125, 132, 18 and 9 designs leave a partial last
        // tile (lanes past the end).
        // Both forms of the kernel: every mode in full, and bounded (several modes).
        std::vector<DesignMetrics> simd(index.size()), bounded(index.size());
        evaluate_designs_separated(tables, index, spec.modes, spec.limits, simd, false);
        evaluate_designs_separated(tables, index, spec.modes, spec.limits, bounded, true);
        for (std::size_t i = 0; i < index.size(); ++i) {
          const DesignMetrics scalar = evaluate_design_separated(tables, index[i], spec.modes, spec.limits);
          const std::string what = name + " job " + std::to_string(j) + (shuffled ? " shuffled" : "") + " design " +
                                   std::to_string(i);
          expect_every_field_identical(simd[i], scalar, what);
          expect_every_field_identical(bounded[i], scalar, what + " bounded");
          ++statuses[scalar.status];
        }
      }
    }
  }
  test::end_of_forced_targets(targets);
  EXPECT_GE(statuses.size(), 3u);  // feasible and several kinds of infeasible
}

TEST(Explore, ResultsAreBitIdenticalForOneAndTwoThreads) {
  const Job job = small_job(5);
  MemorySink one, two;
  ExploreOptions opt;
  opt.block_size = 7;  // many blocks, spanning outer combinations
  {
    oneapi::tbb::global_control c(oneapi::tbb::global_control::max_allowed_parallelism, 1);
    explore(job, one, opt);
  }
  {
    oneapi::tbb::global_control c(oneapi::tbb::global_control::max_allowed_parallelism, 2);
    explore(job, two, opt);
  }
  ASSERT_EQ(one.metrics.size(), 125u);
  ASSERT_EQ(two.metrics.size(), 125u);
  for (std::size_t i = 0; i < one.metrics.size(); ++i) expect_identical(one.metrics[i], two.metrics[i], i);
  ASSERT_EQ(one.best.size(), two.best.size());
  for (std::size_t i = 0; i < one.best.size(); ++i) EXPECT_EQ(one.best[i].index, two.best[i].index);
  EXPECT_TRUE(one.finished);
}

TEST(Explore, BestDesignsAreTheLowestPeakFeasibleOnesWithSeries) {
  const Job job = small_job(5);
  MemorySink sink;
  explore(job, sink);
  std::vector<std::pair<double, std::uint64_t>> feasible;
  for (std::size_t i = 0; i < sink.metrics.size(); ++i)
    if (sink.metrics[i].feasible()) feasible.push_back({sink.metrics[i].peak_torque, i});
  std::sort(feasible.begin(), feasible.end());
  ASSERT_GE(feasible.size(), 3u);
  EXPECT_EQ(sink.feasible, feasible.size());
  ASSERT_EQ(sink.best.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(sink.best[k].index, feasible[k].second);
    ASSERT_EQ(sink.best[k].series.tau.size(), sample_trajectories(job)[0].size());
    double peak = 0;
    for (const Vec3& t : sink.best[k].series.tau) peak = std::max(peak, t.cwiseAbs().maxCoeff());
    EXPECT_EQ(peak, sink.best[k].metrics.peak_torque);
  }
}

TEST(Explore, SelectedDesignsGetTheirDetails) {
  Job job = small_job(3);
  job.studies[0].detail_indices = {0, 13, 26};
  job.output.singularity_fields = true;
  job.output.field_phi = {0.0};
  job.output.field_resolution = 9;
  MemorySink sink;
  ExploreOptions opt;
  opt.ranges = {IndexRange{5, 27}};  // a shard: index 0 is not in it
  explore(job, sink, opt);
  ASSERT_EQ(sink.selected.size(), 2u);
  const SampledTrajectory traj = sample_trajectories(job)[0];
  for (std::size_t k = 0; k < 2; ++k) {
    const BestDesign& d = sink.selected[k];
    EXPECT_EQ(d.index, k == 0 ? 13u : 26u);
    expect_identical(d.metrics, sink.metrics[d.index - 5], d.index);
    EXPECT_EQ(d.field_det_Jp.size(), 81u);
    if (std::isfinite(d.metrics.peak_torque)) {
      ASSERT_EQ(d.series.tau.size(), traj.size());
    }
  }
}

TEST(Explore, InfeasibleDesignsAreRowsWithReasons) {
  Job job = small_job(3);
  job.studies[0].limits.max_torque = 1e-3;  // nothing can move under 1 mN m
  MemorySink sink;
  explore(job, sink);
  ASSERT_EQ(sink.metrics.size(), 27u);
  for (const DesignMetrics& m : sink.metrics) {
    EXPECT_FALSE(m.feasible());
    EXPECT_GE(m.fail_sample, 0);
  }
  EXPECT_TRUE(sink.best.empty());
}

}  // namespace
}  // namespace pkmx
