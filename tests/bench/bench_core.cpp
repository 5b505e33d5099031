// Google Benchmark for one full pose evaluation (IK + Jacobians + margins + inverse dynamics).
// Built with the tests, not run as a test: build/tests/bench_core.
#include <benchmark/benchmark.h>

#include <array>

#include "core/evaluate.hpp"
#include "core/realtime.hpp"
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

// The same with the design packed for the kernel once (PoseEvaluator: the optimiser's loop).
void BM_EvaluatePosePrepared(benchmark::State& state) {
  const pkmx::PoseEvaluator evaluator(pkmx::test::paper_like_design());
  const pkmx::Vec3 v(0.1, -0.2, 0.3), a(1.0, 2.0, -3.0);
  pkmx::Pose p = pkmx::test::central_pose();
  for (auto _ : state) {
    const pkmx::PoseEvaluation ev = evaluator.evaluate(p, v, a, pkmx::WorkingMode{5});
    benchmark::DoNotOptimize(ev.tau);
    p.x() = -p.x();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EvaluatePosePrepared);

// The engine's per-pose route along a trajectory: batches of poses, lanes across the poses
// (PoseEvaluator::evaluate_briefs). Time per pose.
void BM_EvaluatePoseBatch(benchmark::State& state) {
  const pkmx::PoseEvaluator evaluator(pkmx::test::paper_like_design());
  constexpr std::size_t n = pkmx::PoseEvaluator::kMaxBatch;
  std::array<pkmx::Pose, n> p;
  std::array<pkmx::Vec3, n> v, a;
  for (std::size_t k = 0; k < n; ++k) {
    p[k] = pkmx::test::central_pose() + pkmx::Vec3(0.002 * k, -0.001 * k, 0.003 * k);
    v[k] = pkmx::Vec3(0.1, -0.2, 0.3);
    a[k] = pkmx::Vec3(1.0, 2.0, -3.0);
  }
  std::array<pkmx::PoseBrief, n> out;
  for (auto _ : state) {
    evaluator.evaluate_briefs(p.data(), v.data(), a.data(), n, pkmx::WorkingMode{5}, out.data());
    benchmark::DoNotOptimize(out);
    p[0].x() = -p[0].x();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * n));
}
BENCHMARK(BM_EvaluatePoseBatch);

// The scalar reference route (one leg at a time), for comparison.
void BM_EvaluatePoseScalar(benchmark::State& state) {
  const pkmx::Design d = pkmx::test::paper_like_design();
  const pkmx::Vec3 v(0.1, -0.2, 0.3), a(1.0, 2.0, -3.0);
  pkmx::Pose p = pkmx::test::central_pose();
  for (auto _ : state) {
    const pkmx::PoseEvaluation ev = pkmx::evaluate_pose_scalar(d, p, v, a, pkmx::WorkingMode{5});
    benchmark::DoNotOptimize(ev.tau);
    p.x() = -p.x();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EvaluatePoseScalar);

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

// The controller's call (core/realtime.hpp): axes at rest, and moving (the scalar route).
void BM_RealtimeInverseDynamics(benchmark::State& state) {
  pkmx::rt::PreparedDesign prepared;
  pkmx::rt::prepare(pkmx::test::paper_like_design(), pkmx::WorkingMode{5}, prepared);
  const pkmx::Vec3 v(0.1, -0.2, 0.3), a(1.0, 2.0, -3.0);
  const pkmx::rt::AxisState axes{pkmx::Vec3(0.01, -0.02, 0.03), pkmx::Vec3(0.1, 0.0, -0.1), pkmx::Vec3(1.0, 0.5, 0.0)};
  const bool moving = state.range(0) != 0;
  pkmx::Pose p = pkmx::test::central_pose();
  const long before = pkmx::test::g_allocations.load();
  for (auto _ : state) {
    const pkmx::rt::Result r = moving ? pkmx::rt::inverse_dynamics(prepared, p, v, a, axes)
                                      : pkmx::rt::inverse_dynamics(prepared, p, v, a);
    benchmark::DoNotOptimize(r.tau);
    p.x() = -p.x();
  }
  state.counters["allocs_per_call"] =
      benchmark::Counter(static_cast<double>(pkmx::test::g_allocations.load() - before) /
                         static_cast<double>(state.iterations()));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RealtimeInverseDynamics)->ArgName("moving_axes")->Arg(0)->Arg(1);

}  // namespace

BENCHMARK_MAIN();
