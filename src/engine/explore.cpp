#include "engine/explore.hpp"
#include "engine/buildable.hpp"

#include <oneapi/tbb/collaborative_call_once.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/parallel_pipeline.h>
#include <oneapi/tbb/task_arena.h>
#include <oneapi/tbb/task_group.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>

#include "core/evaluate.hpp"
#include "core/kinematics.hpp"

namespace pkmx {

std::vector<SampledTrajectory> sample_trajectories(const Job& job) {
  std::vector<SampledTrajectory> out;
  out.reserve(job.trajectories.size());
  for (const TrajectorySpec& spec : job.trajectories) {
    out.push_back(spec.sample());
    out.back().name = spec.name;
  }
  return out;
}

std::vector<double> field_axis(const OutputSpec& out) {
  std::vector<double> axis(static_cast<std::size_t>(out.field_resolution));
  const double w = out.field_half_width;
  for (int k = 0; k < out.field_resolution; ++k)
    axis[static_cast<std::size_t>(k)] = -w + 2.0 * w * k / (out.field_resolution - 1);
  return axis;
}

std::vector<IndexRange> shard_ranges(const Job& job, std::uint64_t k, std::uint64_t n) {
  std::vector<IndexRange> out;
  for (int s = 0; s < static_cast<int>(job.studies.size()); ++s) out.push_back(shard_range(StudyPlan(job, s).count(), k, n));
  return out;
}

namespace {

// Keeps the k best feasible designs seen so far (lower peak torque; ties: lower index, which
// arrives first because blocks come in index order).
class BestTracker {
 public:
  explicit BestTracker(std::size_t k) : k_(k) {}
  void offer(const DesignPoint& p, const DesignMetrics& m) {
    if (!m.feasible()) return;
    if (best_.size() == k_ && !(m.peak_torque < best_.back().metrics.peak_torque)) return;
    BestDesign b;
    b.index = p.index;
    b.point = p;
    b.metrics = m;
    auto it = best_.begin();
    while (it != best_.end() && !(m.peak_torque < it->metrics.peak_torque)) ++it;
    best_.insert(it, std::move(b));
    if (best_.size() > k_) best_.pop_back();
  }
  std::vector<BestDesign>& best() { return best_; }

 private:
  std::size_t k_;
  std::vector<BestDesign> best_;
};

/// The leg tables of one outer combination, built by the first block that needs them, in the
/// pipeline's parallel stage (not in its serial input stage): blocks that need them meanwhile
/// join the build (collaborative_call_once: the nested parallel loop of the build takes their
/// threads instead of blocking them). The tables are a function of the outer index alone, so
/// who builds them changes nothing in the results.
struct LazyTables {
  std::uint64_t outer = 0;
  oneapi::tbb::collaborative_once_flag once;
  std::shared_ptr<const LegTables> tables;
  std::shared_ptr<const BuildTables> build;  ///< buildable studies only
};

// A study's end whose details are being computed (or are ready) while the next study runs.
struct PendingEnd {
  const StudyPlan* plan = nullptr;
  const DesignExtension* extension = nullptr;
  StudyEnd end;
};

struct Token {
  ResultBlock block;
  std::uint64_t end = 0;
  std::vector<std::shared_ptr<LazyTables>> tables;  // for outer indices first_outer, first_outer + 1, ...
  std::uint64_t first_outer = 0;
};

void fill_fields(const Job& job, const Design& design, WorkingMode mode, BestDesign& best) {
  const std::vector<double> axis = field_axis(job.output);
  const std::size_t n = axis.size();
  const std::size_t total = job.output.field_phi.size() * n * n;
  best.field_det_Jp.assign(total, std::nan(""));
  best.field_type1.assign(total, std::nan(""));
  best.field_type2.assign(total, std::nan(""));
  // The cells of a row, kMaxBatch at a time, through the kernel's batch route (poses in lanes,
  // at rest): the bits of inverse_kinematics + jacobians, which it gives (test_pose_kernel), and
  // unreachable exactly where inverse_kinematics says so.
  constexpr std::size_t kBatch = PoseEvaluator::kMaxBatch;
  const PoseEvaluator evaluator(design);
  // Every cell is independent and written to its own slot: parallel and deterministic.
  oneapi::tbb::parallel_for(std::size_t{0}, job.output.field_phi.size() * n, [&](std::size_t row) {
    const double phi = job.output.field_phi[row / n];
    const double cos_phi = std::cos(phi), sin_phi = std::sin(phi);  // one orientation per row
    const std::size_t iy = row % n;
    std::array<Pose, kBatch> poses;
    std::array<Vec3, kBatch> rest;
    std::array<double, kBatch> cosines, sines;
    std::array<PoseBrief, kBatch> briefs;
    rest.fill(Vec3::Zero());
    cosines.fill(cos_phi);
    sines.fill(sin_phi);
    for (std::size_t first = 0; first < n; first += kBatch) {
      const std::size_t count = std::min(kBatch, n - first);
      for (std::size_t k = 0; k < count; ++k) poses[k] = Pose(axis[first + k], axis[iy], phi);
      evaluator.evaluate_briefs(poses.data(), rest.data(), rest.data(), count, mode, briefs.data(), cosines.data(),
                                sines.data());
      for (std::size_t k = 0; k < count; ++k) {
        const PoseBrief& b = briefs[k];
        if (b.status == PoseStatus::unreachable) continue;
        const std::size_t at = row * n + first + k;
        best.field_det_Jp[at] = b.det_Jp;
        best.field_type1[at] = b.type1_margin;
        best.field_type2[at] = b.type2_margin;
      }
    }
  });
}

}  // namespace

ExploreStats explore(const Job& job, ResultSink& sink, const ExploreOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  ExploreStats stats;
  const std::vector<SampledTrajectory> trajectories = sample_trajectories(job);
  std::vector<StudyPlan> plans;
  std::vector<IndexRange> ranges = options.ranges;
  std::uint64_t total = 0;
  for (int s = 0; s < static_cast<int>(job.studies.size()); ++s) {
    plans.emplace_back(job, s);
    if (ranges.size() <= static_cast<std::size_t>(s)) ranges.push_back({0, plans.back().count()});
    total += ranges[static_cast<std::size_t>(s)].size();
  }
  // The sink's begin (for the results writer: the HDF5 file's creation, its attributes, the
  // design and the trajectories) runs as a task beside the first blocks' evaluation; whatever
  // reaches the sink first waits for it (or runs it), so it still comes before every other call.
  oneapi::tbb::collaborative_once_flag begun;
  std::exception_ptr begin_error;
  auto begin_sink = [&] {
    oneapi::tbb::collaborative_call_once(begun, [&] {
      try {
        sink.begin(job, plans, trajectories);
      } catch (...) {
        begin_error = std::current_exception();
      }
    });
    if (begin_error) std::rethrow_exception(begin_error);
  };
  oneapi::tbb::task_group beginning;  // after what its task uses: a run that throws waits for it
  beginning.run([&] {
    try {
      begin_sink();
    } catch (...) {  // kept in begin_error, thrown where the sink is next needed
    }
  });
  const std::size_t concurrency = static_cast<std::size_t>(oneapi::tbb::this_task_arena::max_concurrency());
  const std::size_t tokens = 2 * concurrency + 2;
  std::uint64_t done = 0;
  // The end of the last finished study, its details computed by `details` (declared after it:
  // a run that throws waits for the task before the end it fills goes away).
  std::optional<PendingEnd> computing;
  oneapi::tbb::task_group details;

  for (const StudyPlan& plan : plans) {
    const StudySpec& spec = plan.spec();
    const std::uint64_t inner = plan.inner_count();
    const IndexRange range = ranges[static_cast<std::size_t>(plan.study_index())];
    std::uint64_t next = range.begin;
    // Blocks small enough that every thread gets several even in a small study, never above
    // the requested size. Values do not depend on the blocking, only the work distribution does.
    const std::uint64_t block_size = std::clamp<std::uint64_t>(range.size() / (8 * concurrency) + 1, 16,
                                                               std::max<std::uint64_t>(16, options.block_size));
    // Tables of the outer combinations most recently handed out; blocks hold what they use.
    // The input stage only hands out the (empty) slot; the first block to need it builds it.
    std::deque<std::shared_ptr<LazyTables>> cache;
    auto tables_for = [&](std::uint64_t outer) {
      for (const auto& t : cache)
        if (t->outer == outer) return t;
      auto t = std::make_shared<LazyTables>();
      t->outer = outer;
      cache.push_back(t);
      if (cache.size() > 4) cache.pop_front();
      return t;
    };
    auto built = [&](LazyTables& lazy) -> const LegTables& {
      oneapi::tbb::collaborative_call_once(lazy.once, [&] {
        const DesignPoint p = plan.decode_outer(lazy.outer);
        const Design d = plan.design(p);
        const SampledTrajectory& traj = trajectories[static_cast<std::size_t>(p.trajectory)];
        lazy.tables = std::make_shared<const LegTables>(d, spec.offsets, traj, spec.modes, spec.limits, true);
        if (spec.buildable) {
          lazy.build = std::make_shared<const BuildTables>(d, spec.offsets, traj, spec.modes, moving_axes(spec), true);
        }
      });
      return *lazy.tables;
    };
    oneapi::tbb::enumerable_thread_specific<BuildScratch> build_scratch;
    BestTracker best(static_cast<std::size_t>(job.output.best_k));
    std::uint64_t feasible = 0;
    // Rows whose details the study asks for (sorted); their metrics are kept as they pass.
    std::vector<BestDesign> selected;
    const std::vector<std::uint64_t>& wanted = spec.detail_indices;
    const DesignExtension* extension =
        options.extension && options.extension->enabled(spec) ? options.extension : nullptr;
    // Extra columns: the buildable measures (engine/buildable.hpp) first, then the extension's.
    std::vector<ExtraColumn> study_columns;
    const std::size_t n_build = spec.buildable ? build_columns().size() : 0;
    for (std::size_t c = 0; c < n_build; ++c) {
      const BuildColumn& bc = build_columns()[c];
      study_columns.push_back({bc.name, bc.units, bc.description});
    }
    if (extension) study_columns.insert(study_columns.end(), extension->columns().begin(), extension->columns().end());
    const std::vector<ExtraColumn>* extra_columns = study_columns.empty() ? nullptr : &study_columns;
    // The sink's side of a finished block: identical for evaluated and restored blocks.
    auto deliver = [&](const ResultBlock& b) {
      begin_sink();
      sink.write(b);
      for (std::size_t j = 0; j < b.points.size(); ++j) {
        best.offer(b.points[j], b.metrics[j]);
        if (b.metrics[j].feasible()) ++feasible;
      }
      if (!b.points.empty()) {
        auto it = std::lower_bound(wanted.begin(), wanted.end(), b.begin);
        for (; it != wanted.end() && *it < b.begin + b.points.size(); ++it) {
          BestDesign d;
          d.index = *it;
          d.point = b.points[*it - b.begin];
          d.metrics = b.metrics[*it - b.begin];
          selected.push_back(std::move(d));
        }
      }
      done += b.points.size();
      if (options.progress) options.progress(done, total);
    };
    if (options.restore) {
      ResultBlock b;
      while (options.restore(plan.study_index(), b)) {
        if (b.begin != next || b.begin + b.metrics.size() > range.end) {
          throw std::runtime_error("checkpoint block out of order for study '" + spec.name + "'");
        }
        b.study = plan.study_index();
        b.restored = true;
        b.extra_columns = extra_columns;
        if (extra_columns && b.extra.size() != b.metrics.size() * extra_columns->size()) {
          throw std::runtime_error("checkpoint block of study '" + spec.name + "' lacks its extra metrics");
        }
        b.points.resize(b.metrics.size());
        for (std::size_t j = 0; j < b.points.size(); ++j) b.points[j] = plan.decode(b.begin + j);
        deliver(b);
        next = b.begin + b.points.size();
        b = ResultBlock{};
      }
    }

    // The blocks in flight are owned here, not by the pipeline: a pipeline cancelled by an
    // exception (a failed write in the sink) drops the items it holds without destroying them,
    // so the filters pass plain pointers and this queue frees whatever is left on unwinding.
    // Both ends are serial_in_order filters: the writer's block is always the oldest.
    std::mutex in_flight_mutex;
    std::deque<std::unique_ptr<Token>> in_flight;
    oneapi::tbb::parallel_pipeline(
        tokens,
        oneapi::tbb::make_filter<void, Token*>(
            oneapi::tbb::filter_mode::serial_in_order,
            [&](oneapi::tbb::flow_control& fc) -> Token* {
              if (next >= range.end || (options.stop && options.stop->load())) {
                if (next < range.end) stats.stopped = true;
                fc.stop();
                return nullptr;
              }
              // Blocks end on multiples of block_size, whatever the range start.
              Token* token = nullptr;
              {
                const std::lock_guard<std::mutex> lock(in_flight_mutex);
                token = in_flight.emplace_back(std::make_unique<Token>()).get();
              }
              const std::uint64_t end = std::min(range.end, (next / block_size + 1) * block_size);
              token->block.study = plan.study_index();
              token->block.begin = next;
              token->end = end;
              token->first_outer = next / inner;
              for (std::uint64_t o = token->first_outer; o <= (end - 1) / inner; ++o) token->tables.push_back(tables_for(o));
              next = end;
              return token;
            }) &
            oneapi::tbb::make_filter<Token*, Token*>(
                oneapi::tbb::filter_mode::parallel,
                [&](Token* token) {
                  ResultBlock& b = token->block;
                  b.points.resize(token->end - b.begin);
                  b.metrics.resize(token->end - b.begin);
                  std::vector<std::array<std::uint32_t, 3>> index(b.points.size());
                  for (std::size_t j = 0; j < b.points.size(); ++j) {
                    b.points[j] = plan.decode(b.begin + j);
                    index[j] = b.points[j].offset_index;
                  }
                  // Runs of points sharing one outer combination share leg tables.
                  for (std::size_t j = 0; j < b.points.size();) {
                    std::size_t e = j;
                    while (e < b.points.size() && b.points[e].outer == b.points[j].outer) ++e;
                    const LegTables& t = built(*token->tables[b.points[j].outer - token->first_outer]);
                    evaluate_designs_separated(t, std::span(index).subspan(j, e - j), spec.modes, spec.limits,
                                               std::span(b.metrics).subspan(j, e - j));
                    j = e;
                  }
                  if (extra_columns) {
                    const std::size_t n = extra_columns->size();
                    b.extra_columns = extra_columns;
                    b.extra.resize(b.points.size() * n);
                    BuildScratch& scratch = build_scratch.local();
                    for (std::size_t j = 0; j < b.points.size(); ++j) {
                      const DesignPoint& p = b.points[j];
                      const Design d = plan.design(p);
                      const SampledTrajectory& traj = trajectories[static_cast<std::size_t>(p.trajectory)];
                      if (n_build > 0) {
                        // The grid's tables (built with the torque tables of the point's outer
                        // combination), the bits of the scalar route.
                        LazyTables& lazy = *token->tables[p.outer - token->first_outer];
                        (void)built(lazy);
                        build_values(apply_build_limits(d, traj, spec, b.metrics[j], *lazy.build, p.offset_index, scratch),
                                     &b.extra[j * n]);
                      }
                      if (extension) extension->evaluate(d, traj, spec, b.metrics[j], &b.extra[j * n + n_build]);
                    }
                  }
                  token->tables.clear();
                  return token;
                }) &
            oneapi::tbb::make_filter<Token*, void>(
                oneapi::tbb::filter_mode::serial_in_order, [&](Token* token) {
                  const ResultBlock& b = token->block;
                  for (const DesignPoint& p : b.points)
                    stats.mode_samples += spec.modes.size() * trajectories[static_cast<std::size_t>(p.trajectory)].size();
                  stats.designs += b.points.size();
                  deliver(b);
                  const std::lock_guard<std::mutex> lock(in_flight_mutex);
                  if (in_flight.empty() || in_flight.front().get() != token) {
                    throw std::logic_error("explore pipeline: blocks delivered out of order");
                  }
                  in_flight.pop_front();
                }));
    if (stats.stopped) break;

    // This study's end: the best and the selected designs' details are computed by a task (one
    // parallel loop over them; fill_fields nests its own) while the next study runs, and handed
    // to the sink after that study's pipeline, in study order. Meanwhile the previous study's
    // end, computed while this study ran, goes to the sink now (beside this study's details).
    details.wait();
    std::optional<PendingEnd> ready = std::move(computing);
    computing.reset();
    PendingEnd& now = computing.emplace();
    now.plan = &plan;
    now.extension = extension;
    now.end.best = std::move(best.best());
    now.end.selected = std::move(selected);
    now.end.feasible = feasible;
    details.run([&job, &trajectories, &now] {
      std::vector<BestDesign*> detailed;
      for (BestDesign& b : now.end.best) detailed.push_back(&b);
      for (BestDesign& b : now.end.selected) detailed.push_back(&b);
      const StudySpec& study = now.plan->spec();
      oneapi::tbb::parallel_for(std::size_t{0}, detailed.size(), [&](std::size_t r) {
        BestDesign& b = *detailed[r];
        const Design d = now.plan->design(b.point);
        const WorkingMode mode{b.metrics.mode};
        const SampledTrajectory& traj = trajectories[static_cast<std::size_t>(b.point.trajectory)];
        if (job.output.torque_series) evaluate_mode_direct(d, traj, mode, study.limits, &b.series);
        if (job.output.singularity_fields) fill_fields(job, d, mode, b);
        if (now.extension) now.extension->best_detail(d, traj, b);
      });
    });
    begin_sink();
    if (ready) sink.end_study(*ready->plan, ready->end);
  }
  details.wait();
  beginning.wait();
  begin_sink();
  if (!stats.stopped && computing) sink.end_study(*computing->plan, computing->end);
  if (!stats.stopped) sink.finish();
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return stats;
}

}  // namespace pkmx
