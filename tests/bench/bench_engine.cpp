// Google Benchmark of the batch kernels: one design point along a trajectory, by the per-pose
// route (the serial baseline any design can use) and by the per-leg tables route, and the
// table build itself. build/tests/bench_engine
#include <benchmark/benchmark.h>

#include "../core/test_designs.hpp"
#include "engine/evaluate.hpp"

namespace {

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

void BM_LegTableBuild(benchmark::State& state) {
  Fixture f;
  for (auto _ : state) {
    benchmark::DoNotOptimize(pkmx::build_leg_table(f.design, 0, f.traj, +1, f.limits));
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(f.traj.size()));
  state.SetLabel("items = leg samples");
}
BENCHMARK(BM_LegTableBuild);

}  // namespace

BENCHMARK_MAIN();
