// Google Benchmark for one full pose evaluation (IK + Jacobians + margins + inverse dynamics).
// Built with the tests, not run as a test: build/tests/bench_core.
#include <benchmark/benchmark.h>

#include "core/evaluate.hpp"
#include "../core/test_designs.hpp"
#include "support/alloc_counter.hpp"

namespace {

void BM_EvaluatePose(benchmark::State& state) {
  const pkmx::Design d = pkmx::test::paper_like_design();
  const pkmx::Vec3 v(0.1, -0.2, 0.3), a(1.0, 2.0, -3.0);
  pkmx::Pose p = pkmx::test::central_pose();
  const long before = pkmx::test::g_allocations.load();
  for (auto _ : state) {
    const pkmx::PoseEvaluation ev = pkmx::evaluate_pose(d, p, v, a, pkmx::WorkingMode{5});
    benchmark::DoNotOptimize(ev.tau);
    p.x() = -p.x();  // vary the input so nothing is hoisted
  }
  state.counters["allocs_per_eval"] =
      benchmark::Counter(static_cast<double>(pkmx::test::g_allocations.load() - before) /
                         static_cast<double>(state.iterations()));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EvaluatePose);

void BM_InverseKinematics(benchmark::State& state) {
  const pkmx::Design d = pkmx::test::paper_like_design();
  pkmx::Pose p = pkmx::test::central_pose();
  for (auto _ : state) {
    const pkmx::IkResult ik = pkmx::inverse_kinematics(d, p, pkmx::WorkingMode{5});
    benchmark::DoNotOptimize(ik.legs[0].u_theta);
    p.x() = -p.x();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_InverseKinematics);

}  // namespace

BENCHMARK_MAIN();
