// pkmx optimise: continuous optimisation of the studies with a [study.optimise] table.
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>

#include "optimise_app.hpp"
#include "common.hpp"

namespace pkmx::cli {
namespace {

std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};
extern "C" void on_optimise_signal(int sig) {
  g_signal.store(sig);
  g_stop.store(true);
}

struct OptimiseCliOptions {
  std::string job, out, study, shard;
  int threads = 0;
  std::int64_t seed = -1;
  bool quiet = false;
  bool resume = false;
};

int run(const OptimiseCliOptions& o) {
  app::OptimiseRunOptions options;
  options.job = o.job;
  options.out = o.out;
  options.threads = o.threads;
  options.study = o.study;
  options.quiet = o.quiet;
  options.resume = o.resume;
  if (o.seed >= 0) options.seed = static_cast<std::uint64_t>(o.seed);
  if (!o.shard.empty()) {
    int k = 0, n = 0;
    char tail = 0;
    if (std::sscanf(o.shard.c_str(), "%d/%d%c", &k, &n, &tail) != 2 || n < 1 || k < 1 || k > n)
      throw UsageError("--shard: expected K/N with 1 <= K <= N (e.g. 2/8), got '" + o.shard + "'");
    options.shard_k = k;
    options.shard_n = n;
  }
  options.stop = &g_stop;
  const bool bar = !o.quiet && isatty(STDERR_FILENO);
  const auto start = std::chrono::steady_clock::now();
  auto last = start - std::chrono::seconds(1);
  if (bar) {
    options.progress = [&](const std::string& study, const opt::Progress& p) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::milliseconds(200)) return;
      last = now;
      char best[32] = "none feasible";
      if (p.best < opt::kInfeasiblePenalty) std::snprintf(best, sizeof best, "%.6g", p.best);
      const double rate = p.seconds > 0 ? static_cast<double>(p.evaluations) / p.seconds : 0.0;
      // \x1b[K: the rest of the line cleared (a shorter line after a longer one).
      if (p.stage.empty())
        std::fprintf(stderr, "\r%s: restart %d generation %d  best %s  %llu evaluations  %.4g/s\x1b[K", study.c_str(),
                     p.restart + 1, p.generation, best, static_cast<unsigned long long>(p.evaluations), rate);
      else
        std::fprintf(stderr, "\r%s: %.*s  best %s  %llu evaluations  %.4g/s\x1b[K", study.c_str(),
                     static_cast<int>(p.stage.size()), p.stage.data(), best, static_cast<unsigned long long>(p.evaluations),
                     rate);
      std::fflush(stderr);
    };
  }
  std::signal(SIGINT, on_optimise_signal);
  std::signal(SIGTERM, on_optimise_signal);
  app::OptimiseRunReport report;
  try {
    report = app::run_optimise(options);
  } catch (const app::OptimiseUsageError& e) {
    throw UsageError(e.what());
  }
  if (bar) std::fputc('\n', stderr);
  if (report.stopped) {
    const int sig = g_signal.load();
    std::fprintf(stderr, "pkmx: interrupted by signal %d; nothing written (%s kept: --resume continues)\n", sig,
                 report.checkpoint.string().c_str());
    return 128 + sig;
  }
  if (report.already_complete) {
    if (!o.quiet) std::fprintf(stderr, "pkmx: %s is complete: nothing to do\n", report.written.string().c_str());
    return kExitOk;
  }
  if (!o.quiet && report.replayed > 0) {
    std::fprintf(stderr, "pkmx: resumed from the checkpoint (%llu evaluations logged)\n",
                 static_cast<unsigned long long>(report.replayed));
  }
  if (!o.quiet) {
    for (const std::string& line : report.lines) std::fprintf(stderr, "pkmx: %s\n", line.c_str());
    const std::uint64_t all = report.evaluations + report.grid_evaluations + report.online_evaluations;
    const std::string online =
        report.online_evaluations ? ", " + std::to_string(report.online_evaluations) + " online" : std::string();
    std::fprintf(stderr, "pkmx: %llu evaluations (%llu optimiser%s, %llu grid start) in %.3f s: %.4g evaluations/s\n",
                 static_cast<unsigned long long>(all), static_cast<unsigned long long>(report.evaluations),
                 online.c_str(), static_cast<unsigned long long>(report.grid_evaluations), report.seconds,
                 static_cast<double>(all) / std::max(report.seconds, 1e-9));
    std::fprintf(stderr, "pkmx: wrote %s\n", report.written.string().c_str());
  }
  return kExitOk;
}

}  // namespace

Runner add_optimise(CLI::App& app) {
  auto o = std::make_shared<OptimiseCliOptions>();
  CLI::App* sub = app.add_subcommand("optimise", "Continuous optimisation (pagmo2) of the studies with a [study.optimise] table; a study with strategy = "
                  "\"online\" then searches its linear-axis paths from the offline optimum (axes moving during the motion)");
  sub->add_option("job", o->job, "Job file (TOML)")->required();
  sub->add_option("-o,--output", o->out,
                  "Output file (default: the job file's name with .optimise.h5, in the current folder); with --shard "
                  "a folder");
  sub->add_option("--threads", o->threads, "Worker threads (default: all cores); results do not depend on it");
  sub->add_option("--seed", o->seed, "Seed for every study (default: each study's seed)")->check(CLI::NonNegativeNumber);
  sub->add_option("--study", o->study, "Optimise only this study");
  sub->add_option("--shard", o->shard,
                  "Run restart K of N (K/N, 1 <= K <= N; seed derived from the job's seed and K) into -o "
                  "DIR/optimise-K-of-N.h5; pkmx merge joins them");
  sub->add_flag("-q,--quiet", o->quiet, "No progress line and no closing lines");
  sub->add_flag("--resume", o->resume,
                "Continue a stopped or killed run from OUT.ckpt (the same result as an uninterrupted run; nothing to do "
                "when OUT is complete)");
  return [o] { return run(*o); };
}

}  // namespace pkmx::cli
