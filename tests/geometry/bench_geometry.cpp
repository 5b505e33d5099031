// Google Benchmark for pkmx_geometry: exact constant-orientation workspaces by the filtered
// (default) and the exact route (issue 13's target: >= 2e4 per second per core for three
// annuli), the batch metrics, the double-precision
// point test and the singularity-free flood fill. Built with the tests, not run as a test:
// build/tests/geometry/bench_geometry.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "geometry/metrics.hpp"
#include "geometry/singularity_free.hpp"
#include "geometry/workspace.hpp"
#include "geometry_fixtures.hpp"

namespace {

using namespace pkmx;
using namespace pkmx::geometry;

/// Three disks (l1 = l2, the paper's machine) at orientations that vary per iteration.
void BM_ConstantOrientationWorkspace_Disks(benchmark::State& state) {
  const Design d = test::cobem_design();
  double phi = 0.0;
  for (auto _ : state) {
    const Workspace ws = constant_orientation_workspace(d, phi);
    benchmark::DoNotOptimize(ws.area());
    phi += 1e-3;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ConstantOrientationWorkspace_Disks);

/// Three true annuli (l1 != l2), six circles: random designs from a fixed pool.
void BM_ConstantOrientationWorkspace_Annuli(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::vector<Design> designs;
  for (int k = 0; k < 64; ++k) designs.push_back(test::random_design(rng));
  std::size_t k = 0;
  for (auto _ : state) {
    const Workspace ws = constant_orientation_workspace(designs[k % designs.size()], 0.1 * static_cast<double>(k % 7));
    benchmark::DoNotOptimize(ws.area());
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ConstantOrientationWorkspace_Annuli);

/// The same ring sets by the exact CGAL route alone (WorkspaceRoute::exact): the filter's
/// "before". Counters: the share of the filtered route's calls that fell back.
void BM_ConstantOrientationWorkspace_Annuli_Exact(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::vector<Design> designs;
  for (int k = 0; k < 64; ++k) designs.push_back(test::random_design(rng));
  std::size_t k = 0;
  for (auto _ : state) {
    const std::array<Ring, 3> rings = leg_rings(designs[k % designs.size()], 0.1 * static_cast<double>(k % 7));
    const Workspace ws = Workspace::intersection_of(rings, WorkspaceRoute::exact);
    benchmark::DoNotOptimize(ws.area());
    ++k;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ConstantOrientationWorkspace_Annuli_Exact);

void BM_ConstantOrientationWorkspace_Disks_Exact(benchmark::State& state) {
  const Design d = test::cobem_design();
  double phi = 0.0;
  for (auto _ : state) {
    const std::array<Ring, 3> rings = leg_rings(d, phi);
    const Workspace ws = Workspace::intersection_of(rings, WorkspaceRoute::exact);
    benchmark::DoNotOptimize(ws.area());
    phi += 1e-3;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ConstantOrientationWorkspace_Disks_Exact);

void BM_WorkspaceMetrics(benchmark::State& state) {
  const Design d = test::cobem_design();
  std::vector<Pose> samples;
  for (int k = 0; k <= 1000; ++k) samples.emplace_back(-0.2 + 4e-4 * k, -0.2 + 4e-4 * k, 7.35e-4 * k);
  SingularityFreeOptions o;
  o.min_type1_margin = 0.05;
  o.min_type2_margin = 0.05;
  o.resolution = static_cast<int>(state.range(0));
  for (auto _ : state) {
    const WorkspaceMetrics m = workspace_metrics(d, 0.0, samples, WorkingMode{7}, o);
    benchmark::DoNotOptimize(m.singularity_free_area);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_WorkspaceMetrics)->Arg(64)->Arg(128)->Arg(256);

void BM_InsideRings(benchmark::State& state) {
  const Design d = test::cobem_design();
  const std::array<Ring, 3> rings = leg_rings(d, 0.2);
  Vec2 p(0.1, -0.3);
  for (auto _ : state) {
    benchmark::DoNotOptimize(inside_rings(rings, p));
    p.x() = -p.x();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_InsideRings);

void BM_ExactLocate(benchmark::State& state) {
  const Workspace ws = constant_orientation_workspace(test::cobem_design(), 0.2);
  Vec2 p(0.1, -0.3);
  for (auto _ : state) {
    benchmark::DoNotOptimize(ws.locate(p));
    p.x() = -p.x();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ExactLocate);

}  // namespace

BENCHMARK_MAIN();
