// Online redundancy on the paper job's 3(P)RRR study (not a test; built with the benchmarks):
// the best offline design of the offset grid, then CMA-ES over 6 control values per axis with
// 0.4 kg carriages, |sdot| <= 2 m/s, |sddot| <= 20 m/s^2. Prints evaluations per second of one
// moving-axis design, the optimisation time and the peak torques.
//   build/tests/bench_online [JOB] [THREADS] [GENERATIONS] [POPULATION] [RESTARTS]
#include <oneapi/tbb/task_arena.h>

#include <chrono>
#include <cstdio>
#include <string>

#include "engine/evaluate.hpp"
#include "engine/sweep.hpp"
#include "job/job.hpp"
#include "optimise/driver.hpp"
#include "optimise/online_problem.hpp"

using namespace pkmx;

int main(int argc, char** argv) {
  const std::string file = argc > 1 ? argv[1] : std::string(PKMX_SOURCE_DIR) + "/jobs/cobem2013.toml";
  const int threads = argc > 2 ? std::stoi(argv[2]) : 2;
  const int generations = argc > 3 ? std::stoi(argv[3]) : 150;
  const int population = argc > 4 ? std::stoi(argv[4]) : 16;
  const int restarts = argc > 5 ? std::stoi(argv[5]) : 2;
  Job job = load_job(file);
  for (Leg& leg : job.design.legs) leg.carriage_mass = 0.4;
  int study = -1;
  for (std::size_t s = 0; s < job.studies.size(); ++s)
    if (job.studies[s].name == "3(P)RRR") study = static_cast<int>(s);
  if (study < 0) return 1;
  const StudyPlan plan(job, study);
  const StudySpec& spec = plan.spec();
  const SampledTrajectory traj = job.trajectories[static_cast<std::size_t>(spec.trajectories[0])].sample();

  // Best offline design of the grid (per-pose route, every mode).
  const auto t0 = std::chrono::steady_clock::now();
  DesignMetrics best;
  Design best_design;
  bool have = false;
  for (std::uint64_t k = 0; k < plan.count(); ++k) {
    const Design d = plan.design(plan.decode(k));
    const DesignMetrics m = evaluate_design_direct(d, traj, spec.modes, spec.limits);
    if (!have || better_candidate(m, best)) {
      best = m;
      best_design = d;
      have = true;
    }
  }
  const double grid_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("offline grid: %llu designs in %.2f s; best %.4f N m, mode %s, offsets %.2f %.2f %.2f\n",
              static_cast<unsigned long long>(plan.count()), grid_s, best.peak_torque,
              WorkingMode{best.mode}.to_string().c_str(), best_design.legs[0].offset, best_design.legs[1].offset,
              best_design.legs[2].offset);

  opt::OnlineSettings settings;
  settings.knots = 6;
  settings.axis_limits.max_speed = 2.0;
  settings.axis_limits.max_acceleration = 20.0;
  const opt::OnlineProblem problem(best_design, WorkingMode{best.mode}, traj, spec.active, spec.limits, settings);

  // Evaluations per second of one moving-axis design (one thread).
  std::vector<double> x = problem.start();
  for (std::size_t j = 0; j < x.size(); ++j) x[j] += 0.02 * ((j % 3) - 1.0);
  double f = 0.0;
  const int n = 400;
  const auto t1 = std::chrono::steady_clock::now();
  double sink = 0.0;
  for (int i = 0; i < n; ++i) {
    x[0] += 1e-9;
    problem.evaluate(x, std::span<double>(&f, 1), {});
    sink += f;
  }
  const double eval_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  std::printf("moving-axis design, %zu samples: %.0f evaluations/s on one thread (%.3f ms each) [%g]\n", traj.size(),
              n / eval_s, 1e3 * eval_s / n, sink > 0 ? 1.0 : 0.0);

  opt::DriverSettings ds;
  ds.algorithm = OptimiseAlgorithm::cmaes;
  ds.population = population;
  ds.generations = generations;
  ds.restarts = restarts;
  ds.seed = 1;
  ds.initial = {problem.start()};
  const auto t2 = std::chrono::steady_clock::now();
  opt::RunResult r;
  tbb::task_arena arena(threads);
  arena.execute([&] { r = opt::optimise(problem, ds); });
  const double opt_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count();
  if (r.best == opt::npos) {
    std::printf("no feasible online design\n");
    return 1;
  }
  const OnlineMetrics m = problem.metrics(r.trace.x_row(r.best));
  std::printf("online (CMA-ES, %d restarts x pop %d x %d gens, %zu evaluations, %d threads): %.2f s\n", restarts,
              population, generations, r.trace.size(), threads, opt_s);
  std::printf("peak torque: offline %.4f N m -> online %.4f N m (%+.1f %%); peak |F| %.2f N, |sdot| %.3f m/s, "
              "|sddot| %.2f m/s^2, margins %.3f / %.3f\n",
              best.peak_torque, m.design.peak_torque, 100.0 * (m.design.peak_torque / best.peak_torque - 1.0),
              m.peak_force, m.peak_axis_speed, m.peak_axis_acceleration, m.design.min_type1_margin,
              m.design.min_type2_margin);
  std::printf("control values:");
  for (const double v : r.trace.x_row(r.best)) std::printf(" %.4f", v);
  std::printf("\n");
  return 0;
}
