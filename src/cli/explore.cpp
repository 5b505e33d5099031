// pkmx explore: every design point of every study, in parallel, into one HDF5 file.
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <optional>

#include "app.hpp"
#include "common.hpp"
#include "engine/explore.hpp"
#include "storage/checkpoint.hpp"
#include "storage/results.hpp"
#include "workspace_extension.hpp"

namespace pkmx::cli {
namespace {

std::atomic<bool> g_stop{false};
std::atomic<int> g_signal{0};
extern "C" void on_signal(int sig) {
  g_signal.store(sig);
  g_stop.store(true);
}

// Installs on_signal for SIGINT and SIGTERM for one run; restores the previous handlers.
class SignalScope {
 public:
  SignalScope() {
    g_stop.store(false);
    g_signal.store(0);
    int_ = std::signal(SIGINT, on_signal);
    term_ = std::signal(SIGTERM, on_signal);
  }
  ~SignalScope() {
    std::signal(SIGINT, int_ == SIG_ERR ? SIG_DFL : int_);
    std::signal(SIGTERM, term_ == SIG_ERR ? SIG_DFL : term_);
  }
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;

 private:
  void (*int_)(int) = SIG_DFL;
  void (*term_)(int) = SIG_DFL;
};

struct ShardSpec {
  std::uint64_t k = 0, n = 1;  // 0-based k
  bool active = false;
};

std::uint64_t env_number(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) return ~std::uint64_t{0};
  char* end = nullptr;
  const unsigned long long x = std::strtoull(v, &end, 10);
  if (*end != '\0') throw UsageError(std::string("--shard slurm: expected ") + name + " to be a number, got '" + v + "'");
  return x;
}

ShardSpec parse_shard(const std::string& text) {
  ShardSpec s;
  if (text.empty()) return s;
  s.active = true;
  if (text == "slurm") {
    const std::uint64_t id = env_number("SLURM_ARRAY_TASK_ID");
    if (id == ~std::uint64_t{0}) {
      throw UsageError("--shard slurm: expected SLURM_ARRAY_TASK_ID in the environment (run inside a Slurm job array, "
                       "sbatch --array=1-N), got none");
    }
    std::uint64_t min = env_number("SLURM_ARRAY_TASK_MIN"), count = env_number("SLURM_ARRAY_TASK_COUNT");
    const std::uint64_t max = env_number("SLURM_ARRAY_TASK_MAX");
    if (min == ~std::uint64_t{0}) min = 0;
    if (count == ~std::uint64_t{0}) {
      if (max == ~std::uint64_t{0}) {
        throw UsageError("--shard slurm: expected SLURM_ARRAY_TASK_COUNT or SLURM_ARRAY_TASK_MAX in the environment, got neither");
      }
      count = max - min + 1;
    }
    if (id < min || id - min >= count) {
      throw UsageError("--shard slurm: SLURM_ARRAY_TASK_ID " + std::to_string(id) + " is outside the array of " +
                       std::to_string(count) + " tasks from " + std::to_string(min));
    }
    s.k = id - min;
    s.n = count;
    return s;
  }
  unsigned long long k = 0, n = 0;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%llu/%llu%c", &k, &n, &tail) != 2 || n == 0 || k < 1 || k > n) {
    throw UsageError("--shard: expected K/N with 1 <= K <= N (e.g. 2/8), or slurm, got '" + text + "'");
  }
  s.k = k - 1;
  s.n = n;
  return s;
}

// Forwards to the results file and logs every newly evaluated block to the checkpoint, which is
// opened on the first new block (so a resumed run first truncates the torn tail, if any).
class CheckpointingSink : public ResultSink {
 public:
  CheckpointingSink(ResultsWriter& writer, std::filesystem::path path, CheckpointHeader header,
                    const CheckpointReader* resumed)
      : writer_(writer), path_(std::move(path)), header_(std::move(header)), resumed_(resumed) {}
  void begin(const Job& job, const std::vector<StudyPlan>& plans, const std::vector<SampledTrajectory>& t) override {
    writer_.begin(job, plans, t);
  }
  void write(const ResultBlock& b) override {
    writer_.write(b);
    if (b.restored) return;
    if (!log_) {
      log_.emplace(path_, header_,
                   resumed_ ? std::optional<std::uint64_t>(resumed_->valid_bytes()) : std::nullopt);
    }
    log_->append(b);
  }
  void end_study(const StudyPlan& p, const StudyEnd& end) override {
    writer_.end_study(p, end);
  }
  void finish() override { writer_.finish(); }
  void sync() {
    if (log_) log_->sync();
  }
  bool logging() const { return log_.has_value(); }
  void remove() {
    if (!log_) log_.emplace(path_, header_, std::nullopt);
    log_->remove();
  }

 private:
  ResultsWriter& writer_;
  std::filesystem::path path_;
  CheckpointHeader header_;
  const CheckpointReader* resumed_;
  std::optional<CheckpointWriter> log_;
};

std::string human_bytes(double b) {
  const char* unit[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (b >= 1024 && u < 4) {
    b /= 1024;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %s", b, unit[u]);
  return buf;
}

std::string human_seconds(double s) {
  char buf[32];
  if (s < 120) {
    std::snprintf(buf, sizeof buf, "%.1f s", s);
  } else if (s < 7200) {
    std::snprintf(buf, sizeof buf, "%.1f min", s / 60);
  } else {
    std::snprintf(buf, sizeof buf, "%.1f h", s / 3600);
  }
  return buf;
}

// Progress on a terminal only: designs done, rate, ETA; redrawn at most 5 times a second.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : enabled_(enabled), start_(std::chrono::steady_clock::now()) {}
  void update(std::uint64_t done, std::uint64_t total) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (done < total && now - last_ < std::chrono::milliseconds(200)) return;
    last_ = now;
    const double t = std::chrono::duration<double>(now - start_).count();
    const double rate = t > 0 ? done / t : 0.0;
    const double frac = total ? static_cast<double>(done) / total : 1.0;
    const int width = 30, fill = static_cast<int>(frac * width);
    std::fprintf(stderr, "\r[%.*s%*s] %5.1f%%  %llu/%llu designs  %.3g/s  ETA %s   ", fill,
                 "##############################", width - fill, "", 100 * frac, static_cast<unsigned long long>(done),
                 static_cast<unsigned long long>(total), rate,
                 rate > 0 ? human_seconds((total - done) / rate).c_str() : "?");
    if (done >= total) std::fputc('\n', stderr);
    std::fflush(stderr);
  }

 private:
  bool enabled_;
  std::chrono::steady_clock::time_point start_, last_{};
};

// Per design row: 13 scalars + 5 triples, about 8 bytes each before compression.
constexpr double kBytesPerRow = 8.0 * (13 + 15);

// At most this many samples and this many values per offset grid take part in the dry run's
// calibration, so --dry-run stays fast whatever the job (it estimates the work, never does it).
constexpr std::size_t kCalibrationSamples = 256;
constexpr std::size_t kCalibrationOffsets = 8;

SampledTrajectory prefix(const SampledTrajectory& t, std::size_t n) {
  SampledTrajectory out;
  out.name = t.name;
  n = std::min(n, t.size());
  out.t.assign(t.t.begin(), t.t.begin() + static_cast<std::ptrdiff_t>(n));
  out.p.assign(t.p.begin(), t.p.begin() + static_cast<std::ptrdiff_t>(n));
  out.pdot.assign(t.pdot.begin(), t.pdot.begin() + static_cast<std::ptrdiff_t>(n));
  out.pddot.assign(t.pddot.begin(), t.pddot.begin() + static_cast<std::ptrdiff_t>(n));
  return out;
}

int dry_run(const Job& job) {
  // Sample counts per trajectory (each sampled once and dropped, keeping only a short prefix
  // for the calibration: the parser bounds every trajectory's samples).
  std::vector<std::uint64_t> sizes;
  std::vector<SampledTrajectory> trajs;
  for (const TrajectorySpec& spec : job.trajectories) {
    const SampledTrajectory t = spec.sample();
    sizes.push_back(t.size());
    trajs.push_back(prefix(t, kCalibrationSamples));
  }
  std::uint64_t total = 0;
  double mode_samples = 0;
  std::printf("%-24s %14s %10s %8s %14s\n", "study", "design points", "modes", "samples", "evaluations");
  for (int s = 0; s < static_cast<int>(job.studies.size()); ++s) {
    const StudyPlan plan(job, s);
    std::uint64_t samples = 0;
    for (const int t : plan.spec().trajectories) samples += sizes[static_cast<std::size_t>(t)];
    const double per_traj = static_cast<double>(plan.count() / plan.spec().trajectories.size());
    const double ev = per_traj * static_cast<double>(samples) * static_cast<double>(plan.spec().modes.size());
    std::printf("%-24s %14llu %10zu %8llu %14.0f\n", plan.spec().name.c_str(), static_cast<unsigned long long>(plan.count()),
                plan.spec().modes.size(), static_cast<unsigned long long>(samples / plan.spec().trajectories.size()), ev);
    total += plan.count();
    mode_samples += ev;
  }
  // Calibrate both costs on the largest study, on a short prefix of its first trajectory and a
  // few values of each offset grid: building the leg tables (per leg-sample) and evaluating up
  // to 512 design points (per pose evaluation).
  double leg_cost = 1e-7, eval_cost = 5e-8, leg_samples_total = 0;
  int largest = -1;
  for (int s = 0; s < static_cast<int>(job.studies.size()); ++s) {
    const StudyPlan plan(job, s);
    if (largest < 0 || plan.count() > StudyPlan(job, largest).count()) largest = s;
    std::uint64_t samples = 0;
    for (const int t : plan.spec().trajectories) samples += sizes[static_cast<std::size_t>(t)];
    const std::uint64_t rows = plan.spec().offsets[0].size() + plan.spec().offsets[1].size() + plan.spec().offsets[2].size();
    leg_samples_total += static_cast<double>(plan.outer_count() / plan.spec().trajectories.size()) *
                         static_cast<double>(rows) * 2.0 * static_cast<double>(samples);
  }
  if (largest >= 0 && total > 0) {
    const StudyPlan plan(job, largest);
    const DesignPoint p0 = plan.decode(0);
    const SampledTrajectory& traj = trajs[static_cast<std::size_t>(p0.trajectory)];
    std::array<Grid, 3> offsets = plan.spec().offsets;
    for (Grid& g : offsets) g.resize(std::min(g.size(), kCalibrationOffsets));
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    const LegTables tables(plan.design(p0), offsets, traj, plan.spec().modes, plan.spec().limits, false);
    const auto t1 = clock::now();
    const std::uint64_t n = std::min<std::uint64_t>(512, offsets[0].size() * offsets[1].size() * offsets[2].size());
    for (std::uint64_t i = 0; i < n; ++i) {
      const std::array<std::uint32_t, 3> index{
          static_cast<std::uint32_t>(i / (offsets[1].size() * offsets[2].size())),
          static_cast<std::uint32_t>(i / offsets[2].size() % offsets[1].size()),
          static_cast<std::uint32_t>(i % offsets[2].size())};
      (void)evaluate_design_separated(tables, index, plan.spec().modes, plan.spec().limits);
    }
    const auto t2 = clock::now();
    const std::size_t rows = offsets[0].size() + offsets[1].size() + offsets[2].size();
    leg_cost = std::chrono::duration<double>(t1 - t0).count() / std::max<double>(1, rows * 2.0 * traj.size());
    eval_cost = std::chrono::duration<double>(t2 - t1).count() /
                std::max<double>(1, static_cast<double>(n) * plan.spec().modes.size() * traj.size());
  }
  // Studies with exact workspace metrics: time a few calls of the extension on their first design.
  double workspace_seconds = 0.0;
  const WorkspaceExtension workspace;
  for (int s = 0; s < static_cast<int>(job.studies.size()); ++s) {
    const StudyPlan plan(job, s);
    if (!workspace.enabled(plan.spec()) || plan.count() == 0) continue;
    const DesignPoint p0 = plan.decode(0);
    std::vector<double> out(workspace.columns().size());
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < 3; ++k) {
      workspace.evaluate(plan.design(p0), trajs[static_cast<std::size_t>(p0.trajectory)], plan.spec(), DesignMetrics{},
                         out.data());
    }
    workspace_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 3.0 * static_cast<double>(plan.count());
  }
  const double seconds = leg_samples_total * leg_cost + mode_samples * eval_cost + workspace_seconds;
  const int cores = oneapi::tbb::info::default_concurrency();
  std::printf("total: %llu design points, %.0f pose evaluations\n", static_cast<unsigned long long>(total), mode_samples);
  std::printf("estimate: %s on one core, %s on %d cores; output about %s before compression\n",
              human_seconds(seconds).c_str(), human_seconds(seconds / cores).c_str(), cores,
              human_bytes(static_cast<double>(total) * kBytesPerRow).c_str());
  return kExitOk;
}

}  // namespace

int run_explore(const ExploreCommand& o) {
  const Job job = load_job(o.job);
  if (o.threads < 0) throw UsageError("--threads: expected a number >= 1 (0 = all cores), got " + std::to_string(o.threads));
  const int threads = o.threads > 0 ? o.threads : oneapi::tbb::info::default_concurrency();
  oneapi::tbb::global_control control(oneapi::tbb::global_control::max_allowed_parallelism,
                                      static_cast<std::size_t>(threads));
  if (o.dry_run) return dry_run(job);

  const ShardSpec shard = parse_shard(o.shard);
  std::filesystem::path out;
  if (shard.active) {
    const std::filesystem::path dir = o.out.empty() ? std::filesystem::path(".") : std::filesystem::path(o.out);
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (!std::filesystem::is_directory(dir)) {
      throw UsageError("-o: expected a folder for the shard files with --shard, got '" + dir.string() + "'");
    }
    out = dir / ("shard-" + std::to_string(shard.k + 1) + "-of-" + std::to_string(shard.n) + ".h5");
  } else {
    out = o.out.empty() ? std::filesystem::path(job.file).filename().replace_extension(".h5") : std::filesystem::path(o.out);
  }
  const std::filesystem::path ckpt = out.string() + ".ckpt";
  CheckpointHeader header{job_hash(job.text), shard.k, shard.n, o.block};

  std::optional<CheckpointReader> resumed;
  std::error_code size_ec;
  if (o.resume && std::filesystem::exists(ckpt) && std::filesystem::file_size(ckpt, size_ec) == 0 && !size_ec) {
    // A run that failed before its checkpoint's header reached the disk (a full disk) made no
    // progress to keep: start afresh.
    std::filesystem::remove(ckpt, size_ec);
  }
  if (o.resume && std::filesystem::exists(ckpt)) {
    try {
      resumed.emplace(ckpt);
    } catch (const std::runtime_error& e) {
      throw UsageError(std::string(e.what()) + "; remove it to start afresh");
    }
    const CheckpointHeader& h = resumed->header();
    if (h.job_hash != header.job_hash || h.shard_k != shard.k || h.shard_n != shard.n) {
      throw UsageError("--resume: " + ckpt.string() + " belongs to another job or shard (" + h.job_hash + ", shard " +
                       std::to_string(h.shard_k + 1) + "/" + std::to_string(h.shard_n) + "); remove it to start afresh");
    }
    header.block_size = h.block_size;  // resumed blocks keep their alignment
  } else if (o.resume && std::filesystem::exists(out)) {
    if (!o.quiet) std::fprintf(stderr, "pkmx: %s is already complete\n", out.string().c_str());
    return kExitOk;
  }

  const SignalScope signals;
  ProgressBar bar(!o.quiet && isatty(STDERR_FILENO));
  ExploreOptions options;
  options.block_size = header.block_size;
  options.stop = &g_stop;
  options.progress = [&](std::uint64_t done, std::uint64_t total) { bar.update(done, total); };
  if (shard.active) options.ranges = shard_ranges(job, shard.k, shard.n);
  if (resumed) options.restore = [&](int study, ResultBlock& b) { return resumed->next(study, b); };
  const WorkspaceExtension workspace;
  options.extension = &workspace;
  const std::string shard_text = shard.active ? std::to_string(shard.k + 1) + "/" + std::to_string(shard.n) : "";
  ResultsWriter writer(out, header.block_size, o.deflate, options.ranges, shard_text);
  CheckpointingSink sink(writer, ckpt, header, resumed ? &*resumed : nullptr);
  ExploreStats stats;
  try {
    stats = explore(job, sink, options);
    if (!stats.stopped) writer.commit();
  } catch (const TrajectoryFileError&) {
    throw;  // a csv trajectory that is bad input (exit 2), read as the run starts: nothing to keep
  } catch (const std::exception& e) {
    // A write failure (a full disk, a quota): keep the progress made for --resume, durably.
    std::string kept = "no progress to keep";
    try {
      sink.sync();
      if (sink.logging()) kept = "progress kept in " + ckpt.string() + " (rerun with --resume once the cause is fixed)";
    } catch (const std::exception& c) {
      kept = std::string("the checkpoint could not be synced either: ") + c.what();
    }
    throw std::runtime_error(std::string(e.what()) + "; no " + out.string() + " written; " + kept);
  }
  if (stats.stopped) {
    sink.sync();
    const int sig = g_signal.load();
    std::fprintf(stderr,
                 "\npkmx: interrupted by signal %d after %llu design points; no %s written; progress kept in %s "
                 "(rerun with --resume)\n",
                 sig, static_cast<unsigned long long>(stats.designs), out.string().c_str(), ckpt.string().c_str());
    return 128 + sig;
  }
  sink.remove();
  if (!o.quiet) {
    std::fprintf(stderr,
                 "pkmx: %llu design points in %.3f s on %d thread%s: %.4g design points/s, %.4g pose evaluations/s\n",
                 static_cast<unsigned long long>(stats.designs), stats.seconds, threads, threads == 1 ? "" : "s",
                 stats.designs / std::max(stats.seconds, 1e-9), stats.mode_samples / std::max(stats.seconds, 1e-9));
    std::fprintf(stderr, "pkmx: wrote %s\n", out.string().c_str());
  }
  return kExitOk;
}

Runner add_explore(CLI::App& app) {
  auto o = std::make_shared<ExploreCommand>();
  CLI::App* sub = app.add_subcommand("explore", "Evaluate every design point of every study into an HDF5 file");
  sub->add_option("job", o->job, "Job file (TOML)")->required();
  sub->add_option("-o,--output", o->out, "Output file (default: the job file's name with .h5, in the current folder)");
  sub->add_option("--threads", o->threads, "Worker threads (default: all cores); results do not depend on it");
  sub->add_flag("--dry-run", o->dry_run, "Print the design-point count and time and size estimates, evaluate nothing");
  sub->add_flag("-q,--quiet", o->quiet, "No progress bar and no closing throughput line");
  sub->add_option("--block", o->block, "HDF5 chunk rows and the largest evaluation block, in design points (default 4096)")
      ->check(CLI::Range(std::uint64_t{1}, std::uint64_t{1} << 24));
  sub->add_option("--deflate", o->deflate, "Compression level 0..9 (default 1)")->check(CLI::Range(0, 9));
  sub->add_option("--shard", o->shard,
                  "Evaluate shard K of N (K/N, 1 <= K <= N) of every study into -o DIR/shard-K-of-N.h5; 'slurm' "
                  "takes K and N from SLURM_ARRAY_TASK_ID/_MIN/_COUNT");
  sub->add_flag("--resume", o->resume,
                "Continue from OUT.ckpt left by a killed or interrupted run (a no-op when OUT is complete)");
  return [o] { return run_explore(*o); };
}

}  // namespace pkmx::cli
