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

}  // namespace

BENCHMARK_MAIN();
