#include "optimise_app.hpp"

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>

#include "workspace_extension.hpp"
#include "engine/explore.hpp"
#include "optimise/design_problem.hpp"

namespace pkmx::app {

namespace {

OptimisedDesign describe_design(const opt::DesignProblem& problem, std::span<const double> x,
                                std::span<const double> objectives, std::int64_t row, bool series) {
  OptimisedDesign d;
  d.row = row;
  d.x.assign(x.begin(), x.end());
  d.objectives.assign(objectives.begin(), objectives.end());
  const DesignPoint p = problem.point(x);
  d.offsets = p.offset;
  d.crank_length = p.crank_length;
  d.coupler_length = p.coupler_length;
  // A study that keeps the design's platform joints: report their circumradius (mean |cb_i|).
  d.platform_radius = std::isnan(p.platform_radius) ? platform_circumradius(problem.design(x)) : p.platform_radius;
  d.metrics = problem.metrics(x);
  if (series) {
    (void)evaluate_mode_direct(problem.design(x), problem.trajectory(), WorkingMode{d.metrics.mode},
                               problem.study().limits, &d.series);
  }
  return d;
}

// The parts of a result that follow from the trace: counts, optimum with its series, front.
void finish(const opt::DesignProblem& problem, opt::RunResult& run, OptimiseStudyResult& s) {
  s.info = problem.info();
  s.trace = std::move(run.trace);
  s.restarts = std::move(run.restarts);
  s.feasible_count = 0;
  for (std::size_t r = 0; r < s.trace.size(); ++r) s.feasible_count += opt::usable(s.trace, r) ? 1 : 0;
  s.optimum.reset();
  s.front.clear();
  if (run.best != opt::npos) {
    s.optimum = describe_design(problem, s.trace.x_row(run.best), s.trace.f_row(run.best),
                                static_cast<std::int64_t>(run.best), true);
  }
  for (const std::size_t m : run.front)
    s.front.push_back(describe_design(problem, s.trace.x_row(m), s.trace.f_row(m), static_cast<std::int64_t>(m), false));
}

std::string fmt(double v, const char* f = "%.4g") {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string offsets_text(const std::array<double, 3>& o) {
  return "(" + fmt(o[0], "%.4f") + ", " + fmt(o[1], "%.4f") + ", " + fmt(o[2], "%.4f") + ")";
}

}  // namespace

std::string describe_result(const OptimiseStudyResult& s) {
  const std::string head = "study '" + s.name + "': ";
  const std::string evals = std::to_string(s.trace.size()) + " evaluations";
  if (s.info.objective_count() > 1) {
    if (s.front.empty()) return head + "no feasible design found in " + evals;
    return head + "front of " + std::to_string(s.front.size()) + " non-dominated designs (" + evals + ", " +
           std::to_string(s.feasible_count) + " feasible)";
  }
  const std::string objective = s.info.objectives.at(0);
  std::string grid;
  const bool have_grid = !s.grid_best.empty();
  if (s.spec.grid_start) {
    grid = have_grid ? "grid best " + fmt(s.grid_best[0].objectives[0], "%.4f") + " at offsets " +
                           offsets_text(s.grid_best[0].offsets)
                     : "no feasible grid design (" + std::to_string(s.grid_count) + " evaluated)";
  }
  if (!s.optimum) return head + (grid.empty() ? "" : grid + "; ") + "no feasible design found in " + evals;
  std::string line = head + (grid.empty() ? "" : grid + " -> ") + "optimum " + objective + " " +
                     fmt(s.optimum->objectives[0], "%.4f") + " at offsets " + offsets_text(s.optimum->offsets);
  if (have_grid && s.grid_best[0].objectives[0] != 0.0) {
    const double change = 100.0 * (s.optimum->objectives[0] - s.grid_best[0].objectives[0]) / std::abs(s.grid_best[0].objectives[0]);
    line += " (" + fmt(change, "%+.2f") + "%)";
  }
  return line + ", mode " + WorkingMode{s.optimum->metrics.mode}.to_string() + ", " + evals;
}

OptimiseRunReport run_optimise(const OptimiseRunOptions& o) {
  const Job job = load_job(o.job);
  if (o.threads < 0) throw OptimiseUsageError("--threads: expected a number >= 1 (0 = all cores), got " + std::to_string(o.threads));
  const int threads = o.threads > 0 ? o.threads : oneapi::tbb::info::default_concurrency();
  oneapi::tbb::global_control control(oneapi::tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  const bool sharded = o.shard_n > 0;
  if (sharded && (o.shard_k < 1 || o.shard_k > o.shard_n))
    throw OptimiseUsageError("--shard: expected K/N with 1 <= K <= N, got " + std::to_string(o.shard_k) + "/" + std::to_string(o.shard_n));

  std::vector<int> chosen;
  for (int s = 0; s < static_cast<int>(job.studies.size()); ++s) {
    const StudySpec& spec = job.studies[static_cast<std::size_t>(s)];
    if (!o.study.empty() && spec.name != o.study) continue;
    if (!o.study.empty() && !spec.optimise)
      throw OptimiseUsageError("--study: study '" + o.study + "' has no [study.optimise] table");
    // Online studies parse (jobs/README.md, [study.online]) but the online search is not wired
    // into pkmx optimise yet (issue #11): refuse rather than silently run the offline search.
    if (spec.optimise && spec.strategy == StudyStrategy::online) {
      throw OptimiseUsageError("study '" + spec.name + "': strategy = \"online\" is not run by pkmx optimise yet");
    }
    if (spec.optimise) chosen.push_back(s);
  }
  if (chosen.empty()) {
    throw OptimiseUsageError(o.study.empty() ? job.file.string() + ": no study has a [study.optimise] table"
                                             : "--study: expected the name of a study of the job, got '" + o.study + "'");
  }
  std::filesystem::path out = o.out;
  if (sharded) {
    const std::filesystem::path dir = o.out.empty() ? std::filesystem::path(".") : o.out;
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (!std::filesystem::is_directory(dir))
      throw OptimiseUsageError("-o: expected a folder for the shard files with --shard, got '" + dir.string() + "'");
    out = dir / ("optimise-" + std::to_string(o.shard_k) + "-of-" + std::to_string(o.shard_n) + ".h5");
  } else if (out.empty()) {
    out = std::filesystem::path(job.file).filename().replace_extension(".optimise.h5");
  }

  const auto trajectories = sample_trajectories(job);
  const cli::WorkspaceExtension workspace;
  OptimiseFile file;
  file.job_file = job.file.string();
  file.job_text = job.text;
  file.job_hash = job_hash(job.text);
  if (sharded) file.shard = std::to_string(o.shard_k) + "/" + std::to_string(o.shard_n);
  OptimiseRunReport report;
  const auto t0 = std::chrono::steady_clock::now();
  std::mutex progress_mutex;
  for (const int index : chosen) {
    const StudySpec& spec = job.studies[static_cast<std::size_t>(index)];
    const opt::DesignProblem problem(job, index, trajectories, &workspace);
    OptimiseStudyResult s;
    s.name = spec.name;
    s.order = index;
    s.trajectory = job.trajectories[static_cast<std::size_t>(problem.trajectory_index())].name;
    s.spec = *spec.optimise;
    if (o.seed) s.spec.seed = *o.seed;

    opt::DriverSettings settings;
    settings.algorithm = s.spec.algorithm;
    settings.population = s.spec.population;
    settings.generations = s.spec.generations;
    settings.budget = s.spec.budget;
    settings.seed = s.spec.seed;
    settings.ftol = s.spec.ftol;
    settings.xtol = s.spec.xtol;
    settings.first_restart = sharded ? o.shard_k - 1 : 0;
    settings.restarts = sharded ? 1 : s.spec.restarts;
    if (sharded) s.spec.restarts = o.shard_n;
    s.first_restart = settings.first_restart;
    s.restart_count = settings.restarts;
    settings.stop = o.stop;
    if (o.progress) {
      settings.progress = [&](const opt::Progress& p) {
        std::lock_guard lock(progress_mutex);
        o.progress(spec.name, p);
      };
    }

    if (s.spec.grid_start) {
      std::vector<std::uint64_t> grid_index;
      const std::vector<double> points = problem.grid_points(&grid_index);
      const opt::Trace grid = opt::evaluate_points(problem, points);
      s.grid_count = grid.size();
      report.grid_evaluations += grid.size();
      for (std::size_t r = 0; r < grid.size(); ++r) s.grid_feasible += opt::usable(grid, r) ? 1 : 0;
      const std::size_t k = s.spec.start_designs > 0 ? static_cast<std::size_t>(s.spec.start_designs)
                                                     : static_cast<std::size_t>(std::max(1, s.spec.population / 4));
      for (const std::size_t r : opt::best_rows(problem.info(), grid, k)) {
        settings.initial.emplace_back(grid.x_row(r).begin(), grid.x_row(r).end());
        OptimisedDesign d = describe_design(problem, grid.x_row(r), grid.f_row(r), static_cast<std::int64_t>(grid_index[r]), false);
        s.grid_best.push_back(std::move(d));
      }
    }
    opt::RunResult run = opt::optimise(problem, settings);
    if (run.stopped) {
      report.stopped = true;
      return report;
    }
    report.evaluations += run.trace.size();
    finish(problem, run, s);
    report.lines.push_back(describe_result(s));
    file.studies.push_back(std::move(s));
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_optimise_file(out, file);
  report.written = out;
  return report;
}

void merge_optimise(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out) {
  if (shards.empty()) throw OptimiseUsageError("merge: expected optimise shard files, got none");
  std::vector<OptimiseFile> files;
  std::map<int, std::size_t> by_k;
  int n = 0;
  for (const auto& path : shards) {
    OptimiseFile f = read_optimise_file(path);
    int k = 0, nn = 0;
    char tail = 0;
    if (f.shard.empty() || std::sscanf(f.shard.c_str(), "%d/%d%c", &k, &nn, &tail) != 2)
      throw OptimiseUsageError(path.string() + ": not an optimise shard (no shard attribute K/N)");
    if (!files.empty() && f.job_hash != files[0].job_hash)
      throw OptimiseUsageError(path.string() + ": shard of another job (" + f.job_hash + ", expected " + files[0].job_hash + ")");
    if (n && nn != n) throw OptimiseUsageError(path.string() + ": shard " + f.shard + " of a split into " + std::to_string(nn) +
                                               ", expected " + std::to_string(n));
    n = nn;
    if (by_k.count(k)) throw OptimiseUsageError(path.string() + ": shard " + f.shard + " given twice");
    by_k[k] = files.size();
    files.push_back(std::move(f));
  }
  for (int k = 1; k <= n; ++k)
    if (!by_k.count(k)) throw OptimiseUsageError("merge: shard " + std::to_string(k) + "/" + std::to_string(n) + " is missing");

  const OptimiseFile& first = files[by_k[1]];
  const Job job = parse_job(first.job_text, first.job_file);
  const auto trajectories = sample_trajectories(job);
  const cli::WorkspaceExtension workspace;
  OptimiseFile merged;
  merged.job_file = first.job_file;
  merged.job_text = first.job_text;
  merged.job_hash = first.job_hash;
  for (std::size_t si = 0; si < first.studies.size(); ++si) {
    OptimiseStudyResult s = first.studies[si];
    const opt::DesignProblem problem(job, s.order, trajectories, &workspace);
    opt::RunResult run;
    run.trace = opt::Trace(problem.info());
    for (int k = 1; k <= n; ++k) {
      const OptimiseFile& f = files[by_k[k]];
      if (f.studies.size() != first.studies.size() || f.studies[si].name != s.name)
        throw OptimiseUsageError("merge: shard " + f.shard + " holds other studies than shard 1/" + std::to_string(n));
      for (opt::RestartSummary r : f.studies[si].restarts) {
        r.first_row = run.trace.size() + r.first_row;
        run.restarts.push_back(r);
      }
      run.trace.append(f.studies[si].trace);
    }
    opt::select_results(problem.info(), run);
    s.first_restart = 0;
    s.restart_count = n;
    finish(problem, run, s);
    merged.studies.push_back(std::move(s));
  }
  write_optimise_file(out, merged);
}

}  // namespace pkmx::app
