// The online gradient against an online value (Google Benchmark): one ordinary evaluation of a
// 905-sample design with moving axes (the paper's machine and line, 0.4 kg carriages), the
// Jacobian of every sample's torques with respect to the control values (exact partials,
// banded), and the gradient of each cost, for 1 and 3 moving axes and 12 control values each.
//   build/tests/bench_gradient
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "core/trajectory.hpp"
#include "engine/evaluate.hpp"
#include "optimise/online_nlp.hpp"

namespace {

using namespace pkmx;

Design paper_machine() {
  Design d;
  const Vec2 bases[3] = {{0.0, 1.33}, {1.15, -0.67}, {-1.15, -0.67}};
  const Vec2 rails[3] = {{-1.0, 0.0}, {0.5, 0.8660254037844386}, {0.5, -0.8660254037844386}};
  for (int i = 0; i < 3; ++i) {
    Leg& leg = d.legs[static_cast<std::size_t>(i)];
    leg.base0 = bases[i];
    leg.rail = rails[i];
    leg.crank_length = leg.coupler_length = 1.0;
    const double a = (90.0 + 120.0 * i) * 3.14159265358979323846 / 180.0;
    leg.platform_joint = Vec2(0.2 * std::cos(a), 0.2 * std::sin(a));
    leg.crank = {0.4, 0.5, bar_inertia(0.4, 1.0)};
    leg.coupler = {0.4, 0.5, bar_inertia(0.4, 1.0)};
    leg.carriage_mass = 0.4;
  }
  d.platform = {0.4, 0.008};
  d.characteristic_length = platform_circumradius(d);
  return d;
}

struct Fixture {
  Design design = paper_machine();
  SampledTrajectory traj = sample_line(Pose(-0.2, -0.2, 0.0), Pose(0.2, 0.2, 0.735), TimeScaling(Profile::quintic),
                                       SegmentTiming{std::nullopt, 4.0, 5.2}, 1000.0);
  StudyLimits limits;
  WorkingMode mode{7};
  Fixture() {
    limits.min_type1_margin = limits.min_type2_margin = 0.05;
    double margin = -1.0;
    for (const WorkingMode m : all_working_modes()) {
      const DesignMetrics dm = evaluate_mode_direct(design, traj, m, limits);
      if (dm.feasible() && dm.min_type2_margin > margin) {
        margin = dm.min_type2_margin;
        mode = m;
      }
    }
  }
  opt::OnlineProblem problem(std::vector<int> active) const {
    opt::OnlineSettings s;
    s.knots = 12;
    s.axis_limits.max_speed = 2.0;
    s.axis_limits.max_acceleration = 20.0;
    return opt::OnlineProblem(design, mode, traj, std::move(active), limits, s);
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

std::vector<double> point(const opt::OnlineProblem& p) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-0.01, 0.01);
  std::vector<double> x = p.start();
  for (double& v : x) v += u(rng);
  return x;
}

std::vector<int> axes(int n) { return n == 1 ? std::vector<int>{0} : std::vector<int>{0, 1, 2}; }

void Value(benchmark::State& state) {
  const opt::OnlineProblem p = fixture().problem(axes(static_cast<int>(state.range(0))));
  const std::vector<double> x = point(p);
  for (auto _ : state) benchmark::DoNotOptimize(p.metrics(x));
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(fixture().traj.size()));
}
BENCHMARK(Value)->Arg(1)->Arg(3)->Unit(benchmark::kMicrosecond);

void TorqueJacobian(benchmark::State& state) {
  const opt::OnlineProblem p = fixture().problem(axes(static_cast<int>(state.range(0))));
  const std::vector<double> x = point(p);
  std::vector<double> tau;
  opt::BandedJacobian jac;
  for (auto _ : state) benchmark::DoNotOptimize(opt::online_torque_jacobian(p, x, tau, jac));
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(fixture().traj.size()));
}
BENCHMARK(TorqueJacobian)->Arg(1)->Arg(3)->Unit(benchmark::kMicrosecond);

void EnergyGradient(benchmark::State& state) {
  const opt::OnlineProblem p = fixture().problem(axes(static_cast<int>(state.range(0))));
  const std::vector<double> x = point(p);
  std::vector<double> g(x.size());
  double v = 0.0;
  for (auto _ : state) benchmark::DoNotOptimize(opt::online_cost_gradient(p, opt::OnlineCost::energy, x, v, g));
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(fixture().traj.size()));
}
BENCHMARK(EnergyGradient)->Arg(1)->Arg(3)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
