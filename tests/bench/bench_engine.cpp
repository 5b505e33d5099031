// Google Benchmark of the batch kernels: one design point along a trajectory, by the per-pose
// route (the serial baseline any design can use) and by the per-leg tables route, and the
// table build itself; and one online evaluation (moving axes) of the online benchmark's design
// by the scalar reference route and by the lanes. build/tests/bench_engine
#include <benchmark/benchmark.h>

#include <string>

#include "../core/test_designs.hpp"
#include "engine/evaluate.hpp"
#include "engine/online.hpp"
#include "engine/sweep.hpp"
#include "job/job.hpp"

namespace {

using namespace pkmx;

struct Fixture {
  pkmx::Design design = pkmx::test::paper_like_design();
  pkmx::SampledTrajectory traj = pkmx::sample_line(pkmx::Pose(-0.15, -0.1, 0.0), pkmx::Pose(0.15, 0.12, 0.35),
                                                   pkmx::TimeScaling(pkmx::Profile::quintic),
                                                   pkmx::SegmentTiming{0.85, std::nullopt, std::nullopt}, 1000.0);
  std::array<pkmx::Grid, 3> offsets{pkmx::Grid{-0.2, 0.0, 0.2}, pkmx::Grid{-0.2, 0.0, 0.2}, pkmx::Grid{-0.2, 0.0, 0.2}};
  std::vector<pkmx::WorkingMode> modes{pkmx::WorkingMode{7}};
  pkmx::StudyLimits limits;
};

void BM_DesignPerPose(benchmark::State& state) {
  Fixture f;
  for (auto _ : state) {
    benchmark::DoNotOptimize(pkmx::evaluate_mode_direct(f.design, f.traj, f.modes[0], f.limits));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(f.traj.size()));
  state.SetLabel("items = pose evaluations");
}
BENCHMARK(BM_DesignPerPose);

void BM_DesignFromLegTables(benchmark::State& state) {
  Fixture f;
  const pkmx::LegTables tables(f.design, f.offsets, f.traj, f.modes, f.limits, false);
  std::uint32_t k = 0;
  for (auto _ : state) {
    const std::array<std::uint32_t, 3> idx{k % 3, (k / 3) % 3, (k / 9) % 3};
    benchmark::DoNotOptimize(pkmx::evaluate_mode_separated(tables, idx, f.modes[0], f.limits));
    ++k;
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(f.traj.size()));
  state.SetLabel("items = pose evaluations");
}
BENCHMARK(BM_DesignFromLegTables);

// The tiled SIMD route over a whole 21^3 offset grid at 851 samples, one mode (the shape of
// tests/bench/offsets21.toml): what the explorer's parallel stage runs per block.
void BM_DesignsFromLegTables21(benchmark::State& state) {
  Fixture f;
  f.traj = pkmx::sample_line(pkmx::Pose(-0.2, -0.2, 0.0), pkmx::Pose(0.2, 0.2, 0.735),
                             pkmx::TimeScaling(pkmx::Profile::quintic),
                             pkmx::SegmentTiming{0.85, std::nullopt, std::nullopt}, 1000.0);
  pkmx::Grid g;
  for (int k = 0; k <= 20; ++k) g.push_back(-0.5 + 0.05 * k);
  f.offsets = {g, g, g};
  const pkmx::LegTables tables(f.design, f.offsets, f.traj, f.modes, f.limits, false);
  std::vector<std::array<std::uint32_t, 3>> index;
  for (std::uint32_t i = 0; i < 21 * 21 * 21; ++i) index.push_back({i / 441, i / 21 % 21, i % 21});
  std::vector<pkmx::DesignMetrics> out(index.size());
  for (auto _ : state) {
    pkmx::evaluate_designs_separated(tables, index, f.modes, f.limits, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(index.size() * f.traj.size()));
  state.SetLabel("items = design-samples");
}
BENCHMARK(BM_DesignsFromLegTables21)->Unit(benchmark::kMillisecond);

void BM_LegTableBuild(benchmark::State& state) {
  Fixture f;
  for (auto _ : state) {
    benchmark::DoNotOptimize(pkmx::build_leg_table(f.design, 0, f.traj, +1, f.limits));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(f.traj.size()));
  state.SetLabel("items = leg samples");
}
BENCHMARK(BM_LegTableBuild);

// bench_online's design: the paper job's 3(P)RRR study (905 samples), its best grid design
// (offsets 0.40, -0.50, 0.40, mode -++), 0.4 kg carriages, every axis on 6 control values
// around its offset, as bench_online perturbs its start.
struct OnlineFixture {
  Job job = load_job(std::string(PKMX_SOURCE_DIR) + "/jobs/cobem2013.toml");
  Design design = job.design;
  SampledTrajectory traj;
  StudyLimits limits;
  AxisPathBasis basis{6, 1.0};
  AxisPathTable table;
  TrajectoryLanes trig;
  std::array<std::vector<double>, 3> values;
  AxisPaths paths;
  WorkingMode mode = *WorkingMode::parse("-++");

  OnlineFixture() {
    int study = 0;
    for (std::size_t s = 0; s < job.studies.size(); ++s)
      if (job.studies[s].name == "3(P)RRR") study = static_cast<int>(s);
    const StudyPlan plan(job, study);
    traj = job.trajectories[static_cast<std::size_t>(plan.spec().trajectories[0])].sample();
    limits = plan.spec().limits;
    const double offsets[3] = {0.40, -0.50, 0.40};
    for (std::size_t i = 0; i < 3; ++i) {
      design.legs[i].offset = offsets[i];
      design.legs[i].carriage_mass = 0.4;
    }
    basis = AxisPathBasis(6, traj.duration());
    table = AxisPathTable(basis, traj.t);
    trig = TrajectoryLanes(traj);
    paths.table = &table;
    for (std::size_t i = 0; i < 3; ++i) {
      for (std::size_t j = 0; j < 6; ++j) values[i].push_back(offsets[i] + 0.02 * (((6 * i + j) % 3) - 1.0));
      paths.values[i] = values[i];
    }
  }
};

// Arg 0: evaluate_online_scalar (the reference, what evaluate_online did before the lanes);
// arg 1: evaluate_online with the trajectory in lanes given (as OnlineProblem calls it).
void BM_OnlineDesign(benchmark::State& state) {
  const OnlineFixture f;
  const bool lanes = state.range(0) != 0;
  AxisLimits axis;
  axis.max_speed = 2.0;
  axis.max_acceleration = 20.0;
  for (auto _ : state) {
    const OnlineMetrics m = lanes ? evaluate_online(f.design, f.traj, f.mode, f.paths, f.limits, axis, nullptr, &f.trig)
                                  : evaluate_online_scalar(f.design, f.traj, f.mode, f.paths, f.limits, axis);
    benchmark::DoNotOptimize(m);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(f.traj.size()));
  state.SetLabel(std::to_string(f.traj.size()) + " samples; items = samples");
}
BENCHMARK(BM_OnlineDesign)->ArgName("lanes")->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
