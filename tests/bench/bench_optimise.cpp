// Google Benchmark of one design-problem evaluation for the optimiser (the paper job's 3(P)RRR
// offsets, all 8 modes), beside the per-pose route it is built on: the items are pose
// evaluations (samples x modes), so the two rates should agree (no cost added by the layer).
// build/tests/bench_optimise
#include <benchmark/benchmark.h>

#include "engine/explore.hpp"
#include "optimise/design_problem.hpp"

namespace {

struct Paper {
  pkmx::Job job = pkmx::load_job(PKMX_SOURCE_DIR "/jobs/cobem2013.toml");
  std::vector<pkmx::SampledTrajectory> trajectories = pkmx::sample_trajectories(job);
  int study = 3;  // 3(P)RRR
};

void BM_DesignProblemEvaluate(benchmark::State& state) {
  const Paper p;
  const pkmx::opt::DesignProblem problem(p.job, p.study, p.trajectories);
  const std::vector<double> x{0.4, -0.5, 0.4};
  std::vector<double> f(problem.info().objective_count()), extra(problem.info().extra_count());
  for (auto _ : state) benchmark::DoNotOptimize(problem.evaluate(x, f, extra));
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(problem.trajectory().size() *
                                                                           problem.study().modes.size()));
  state.SetLabel("items = pose evaluations (samples x modes)");
}
BENCHMARK(BM_DesignProblemEvaluate);

void BM_PerPoseAllModes(benchmark::State& state) {
  const Paper p;
  const pkmx::opt::DesignProblem problem(p.job, p.study, p.trajectories);
  const pkmx::Design d = problem.design(std::vector<double>{0.4, -0.5, 0.4});
  for (auto _ : state)
    benchmark::DoNotOptimize(pkmx::evaluate_design_direct(d, problem.trajectory(), problem.study().modes, problem.study().limits));
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(problem.trajectory().size() *
                                                                           problem.study().modes.size()));
  state.SetLabel("items = pose evaluations (samples x modes)");
}
BENCHMARK(BM_PerPoseAllModes);

}  // namespace

BENCHMARK_MAIN();
