#include "optimise_app.hpp"

#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>

#include "workspace_extension.hpp"
#include "engine/explore.hpp"
#include "optimise/design_problem.hpp"
#include "optimise/codesign.hpp"
#include "optimise/online_nlp.hpp"
#include "optimise/online_problem.hpp"
#include "storage/byte_io.hpp"
#include "storage/optimise_checkpoint.hpp"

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

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}

// ---- the online stage --------------------------------------------------------------------------

// The study's online settings as the online problem takes them.
// The online cost of an objective of an online study (validated in run_optimise).
opt::OnlineCost online_cost(OptimiseObjective objective) {
  switch (objective) {
    case OptimiseObjective::rms_torque: return opt::OnlineCost::rms_torque;
    case OptimiseObjective::energy: return opt::OnlineCost::energy;
    case OptimiseObjective::peak_force: return opt::OnlineCost::peak_force;
    case OptimiseObjective::peak_axis_acceleration: return opt::OnlineCost::peak_axis_acceleration;
    default: return opt::OnlineCost::peak_torque;
  }
}


opt::OnlineSettings online_settings(const StudySpec& study, int knots = 0, bool first_only = false) {
  const OnlineSpec& spec = *study.online;
  opt::OnlineSettings o;
  o.buildable = study.buildable;
  o.knots = knots > 0 ? knots : spec.knots;
  o.costs.clear();
  for (const OptimiseObjective obj : spec.objectives) o.costs.push_back(online_cost(obj));
  if (first_only) o.costs.resize(1);
  o.axis_limits.max_speed = spec.max_axis_speed;
  o.axis_limits.max_acceleration = spec.max_axis_acceleration;
  o.axis_limits.max_force = spec.max_axis_force.value_or(std::numeric_limits<double>::infinity());
  o.force_weight = spec.force_weight;
  return o;
}

// The online record of study s before its search: the settings, the knot vector, and either the
// offline optimum it starts from or the reason it does not run.
OnlineStudyResult online_header(const opt::DesignProblem& problem, const OptimiseStudyResult& s) {
  const OnlineSpec& spec = *problem.study().online;
  OnlineStudyResult o;
  o.knots = spec.knots;
  o.degree = kAxisPathDegree;
  o.duration = problem.trajectory().duration();
  for (const int a : problem.study().active) o.active.push_back(a + 1);
  const opt::OnlineSettings settings = online_settings(problem.study());
  o.method = to_string(spec.method);
  o.objective = to_string(spec.objectives.at(0));
  o.max_axis_speed = settings.axis_limits.max_speed;
  o.max_axis_acceleration = settings.axis_limits.max_acceleration;
  o.max_axis_force = settings.axis_limits.max_force;
  o.force_weight = settings.force_weight;
  const AxisPathBasis basis(spec.knots, o.duration > 0.0 ? o.duration : 1.0);
  o.knot_vector.assign(basis.knot_vector().begin(), basis.knot_vector().end());
  o.offline_max_torque = DesignMetrics::nan();
  if (s.optimum) {
    const Design d = problem.design(s.optimum->x);
    for (std::size_t i = 0; i < 3; ++i) o.carriage_mass[i] = d.legs[i].carriage_mass;
    o.offline_max_torque = s.optimum->metrics.peak_torque;
    o.mode = s.optimum->metrics.mode;
  } else {
    const Design d = problem.design(std::vector<double>(problem.info().lower));
    for (std::size_t i = 0; i < 3; ++i) o.carriage_mass[i] = d.legs[i].carriage_mass;
    o.start_reason = "no feasible offline design";
  }
  return o;
}

// The online problem of study s, from its offline optimum (which must exist).
opt::OnlineProblem online_problem(const opt::DesignProblem& problem, const OptimiseStudyResult& s) {
  return opt::OnlineProblem(problem.design(s.optimum->x), WorkingMode{s.optimum->metrics.mode}, problem.trajectory(),
                            problem.study().active, problem.study().limits,
                            online_settings(problem.study()));
}

// The knot counts an online study solves at: coarse_knots, 2k - 1, ... up to knots (the last
// step to knots is a fit when it is not nested), or knots alone without refine.
std::vector<int> online_levels(const OnlineSpec& spec) {
  if (!spec.refine || spec.coarse_knots >= spec.knots) return {spec.knots};
  std::vector<int> levels{spec.coarse_knots};
  while (levels.back() < spec.knots) levels.push_back(std::min(2 * levels.back() - 1, spec.knots));
  return levels;
}

struct OnlineSearch {
  opt::RunResult run;  ///< at the finest level: its trace, restarts, best
  std::vector<OnlineStudyResult::Stage> stages;
  bool stopped = false;
};

// One finished SLSQP start of the online search as a checkpoint blob (OptimiseCheckpoint::
// append_blob): its stage rows, its SLSQP evaluations and its trace rows at the finest level;
// for a solve of the front's sweep also its result (the next solve's start).
struct StartRecord {
  std::vector<OnlineStudyResult::Stage> stages;
  int slsqp_evaluations = 0;
  opt::Trace trace;
  std::vector<double> x;
  double cost = 0.0;
  bool feasible = false;
};

std::vector<unsigned char> encode(const StartRecord& r) {
  ByteWriter b;
  b.put(static_cast<std::uint64_t>(r.stages.size()));
  for (const auto& st : r.stages) {
    b.put_string(st.kind);
    b.put(st.knots);
    b.put(st.start);
    b.put(st.evaluations);
    b.put(st.gradient_evaluations);
    b.put(st.cost);
  }
  b.put(static_cast<std::int64_t>(r.slsqp_evaluations));
  b.put_vector(r.trace.x);
  b.put_vector(r.trace.f);
  b.put_vector(r.trace.extra);
  b.put_vector(r.trace.violation);
  b.put_vector(r.trace.status);
  b.put_vector(r.trace.generation);
  b.put_vector(r.trace.restart);
  b.put_vector(r.x);
  b.put(r.cost);
  b.put(static_cast<std::int64_t>(r.feasible ? 1 : 0));
  return std::move(b.data);
}

// False for bytes of another shape (the start is then solved again).
bool decode(const std::vector<unsigned char>& bytes, const opt::ProblemInfo& info, StartRecord& r) {
  ByteReader in{bytes.data(), 0, bytes.size()};
  std::uint64_t n = 0;
  if (!in.get(n) || n > 1000) return false;
  r.stages.resize(n);
  for (auto& st : r.stages) {
    if (!in.get_string(st.kind) || !in.get(st.knots) || !in.get(st.start) || !in.get(st.evaluations) ||
        !in.get(st.gradient_evaluations) || !in.get(st.cost))
      return false;
  }
  std::int64_t evals = 0;
  if (!in.get(evals)) return false;
  r.slsqp_evaluations = static_cast<int>(evals);
  r.trace = opt::Trace(info);
  opt::Trace& t = r.trace;
  if (!in.get_vector(t.x) || !in.get_vector(t.f) || !in.get_vector(t.extra) || !in.get_vector(t.violation) ||
      !in.get_vector(t.status) || !in.get_vector(t.generation) || !in.get_vector(t.restart))
    return false;
  std::int64_t feasible = 0;
  if (!in.get_vector(r.x) || !in.get(r.cost) || !in.get(feasible) || !in.done()) return false;
  r.feasible = feasible != 0;
  const std::size_t rows = t.violation.size();
  return t.x.size() == rows * t.dimension && t.f.size() == rows * t.objectives && t.extra.size() == rows * t.extras &&
         t.status.size() == rows && t.generation.size() == rows && t.restart.size() == rows;
}

// SLSQP starts appear in the online trace as restarts kNlpRestart + 100 g + i: start i of global
// restart g (the same numbers whether a process runs every restart or a shard one).
constexpr int kNlpRestart = 10000;

// Distinct starts only: a start within 2 % of the bound widths of an earlier one (a converged
// population's neighbours) would find the same optimum.
std::vector<std::vector<double>> distinct_starts(std::vector<std::vector<double>> starts, const opt::ProblemInfo& info) {
  std::vector<std::vector<double>> out;
  for (auto& x : starts) {
    bool close = false;
    for (const auto& y : out) {
      double d = 0.0;
      for (std::size_t j = 0; j < x.size(); ++j) d = std::max(d, std::abs(x[j] - y[j]) / (info.upper[j] - info.lower[j]));
      close |= d < 0.02;
    }
    if (!close) out.push_back(std::move(x));
  }
  return out;
}

// SLSQP's settings for an online study's local stage: its [study.online] budget and tolerance,
// stopped with the run.
opt::OnlineNlpSettings nlp_settings(const OnlineSpec& spec, const opt::DriverSettings& base) {
  opt::OnlineNlpSettings ns;
  ns.nlp.max_evaluations = spec.nlp_evaluations;
  ns.nlp.ftol_rel = spec.nlp_tolerance;
  if (base.stop) ns.nlp.stop = [flag = base.stop] { return flag->load(); };
  return ns;
}

// The online search of study s from its offline optimum: the global stage (CMA-ES, unless
// method = "nlp") at the first level, then SLSQP from the global stage's best distinct points of
// each restart (restart 0 also from the offline optimum's constant paths), each carried through
// the levels (lifted exactly where nested, then solved again). The stored trace holds the finest
// level's evaluations, restart by restart: the global restart's rows when it ran there, then
// (restart 0) the offline optimum's constant paths, then every point its SLSQP starts visited
// there, each an ordinary evaluation. Deterministic: the starts run in parallel, each serially,
// and their rows are placed in that fixed order, so shards merge to one process's file.
OnlineSearch run_online_search(const opt::DesignProblem& problem, const OptimiseStudyResult& s,
                               const opt::DriverSettings& base, int first_restart, int restarts,
                               const std::function<void(const opt::Progress&)>& progress, OptimiseCheckpoint* ckpt) {
  const StudySpec& study = problem.study();
  const OnlineSpec& spec = *study.online;
  const std::vector<int> levels = online_levels(spec);
  const Design design = problem.design(s.optimum->x);
  const WorkingMode mode{s.optimum->metrics.mode};
  auto make = [&](int knots) {
    return opt::OnlineProblem(design, mode, problem.trajectory(), study.active, study.limits,
                              online_settings(study, knots));
  };
  std::vector<opt::OnlineProblem> problems;
  for (const int k : levels) problems.push_back(make(k));
  const opt::OnlineProblem& coarse = problems.front();
  const opt::OnlineProblem& fine = problems.back();
  // The global stage minimises the first objective alone (CMA-ES is single-objective); with two
  // objectives its rows are not stored (the trace has both objectives).
  const bool front = spec.objectives.size() > 1;
  const opt::OnlineProblem coarse_single(design, mode, problem.trajectory(), study.active, study.limits,
                                         online_settings(study, levels.front(), true));
  const double nan = DesignMetrics::nan();
  OnlineSearch out;
  out.run.trace = opt::Trace(fine.info());
  // The local stage's progress line: every start's ordinary evaluations so far and the best
  // feasible cost of all of them (the starts run in parallel; the line is all they share).
  const auto began = std::chrono::steady_clock::now();
  std::atomic<std::uint64_t> local_visits{0};
  std::atomic<double> local_best{std::numeric_limits<double>::infinity()};
  auto local_progress = [&](int restart, std::string stage) -> std::function<void(double)> {
    if (!progress) return {};
    return [&, restart, stage = std::move(stage)](double best) {
      const std::uint64_t n = local_visits.fetch_add(1, std::memory_order_relaxed) + 1;
      double b = local_best.load(std::memory_order_relaxed);
      while (best < b && !local_best.compare_exchange_weak(b, best, std::memory_order_relaxed)) {
      }
      b = std::min(b, best);
      opt::Progress p;
      p.restart = restart;
      p.evaluations = n;
      p.best = std::isfinite(b) ? b : opt::kInfeasiblePenalty;
      p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - began).count();
      p.stage = stage;
      progress(p);
    };
  };

  // Global stage, and the starts of each of its restarts.
  struct Group {
    int restart = 0;
    opt::Trace global;                      // rows kept at the finest level (empty otherwise)
    std::vector<opt::RestartSummary> summary;
    std::vector<std::vector<double>> starts;
    std::optional<OnlineStudyResult::Stage> stage;  // the global restart's
  };
  std::vector<Group> groups;
  const bool global_at_fine = levels.size() == 1 && !front;
  if (spec.method != OnlineMethod::nlp) {
    opt::DriverSettings os = base;
    os.first_restart = first_restart;
    os.restarts = restarts;
    os.initial = {coarse.start()};  // the offline optimum (constant paths): never worse than offline
    os.progress = progress;
    opt::RunResult global = opt::optimise(coarse_single, os);
    if (global.stopped) {
      out.stopped = true;
      return out;
    }
    if (spec.method == OnlineMethod::cmaes && global_at_fine) {
      out.stages.push_back({"cmaes", levels.front(), -1, static_cast<std::int64_t>(global.trace.size()), 0,
                            global.best != opt::npos ? global.trace.f_row(global.best)[0] : nan});
      out.run = std::move(global);
      return out;
    }
    for (const opt::RestartSummary& r : global.restarts) {
      Group g;
      g.restart = r.restart;
      opt::Trace rows = global.trace.slice(r.first_row, r.evaluations);
      std::vector<std::vector<double>> starts;
      if (r.restart == 0) starts.push_back(coarse.start());
      for (const std::size_t row : opt::best_rows(coarse_single.info(), rows, static_cast<std::size_t>(spec.starts)))
        starts.emplace_back(rows.x_row(row).begin(), rows.x_row(row).end());
      g.starts = distinct_starts(std::move(starts), coarse.info());
      if (spec.method == OnlineMethod::cmaes && g.starts.size() > 2) g.starts.resize(2);  // its best, carried on
      const std::size_t best = opt::best_row(coarse_single.info(), rows);
      g.stage = OnlineStudyResult::Stage{"cmaes", levels.front(), -1, static_cast<std::int64_t>(rows.size()), 0,
                                         best != opt::npos && opt::usable(rows, best) ? rows.f_row(best)[0] : nan};
      if (global_at_fine) {
        opt::RestartSummary rs = r;
        rs.first_row = 0;
        g.summary.push_back(rs);
        g.global = std::move(rows);
      }
      groups.push_back(std::move(g));
    }
  } else {
    // Local only: the offline optimum and the offline stage's best distinct designs in the same
    // mode, as constant paths.
    Group g;
    g.restart = first_restart;
    std::vector<std::vector<double>> starts{coarse.start()};
    for (const std::size_t r : opt::best_rows(problem.info(), s.trace, 4 * static_cast<std::size_t>(spec.starts))) {
      if (static_cast<std::int32_t>(s.trace.extra_row(r)[opt::DesignProblem::extra_mode]) != static_cast<std::int32_t>(mode.bits))
        continue;
      const Design d = problem.design(s.trace.x_row(r));
      std::vector<double> x;
      for (const int a : study.active)
        x.insert(x.end(), static_cast<std::size_t>(levels.front()), d.legs[static_cast<std::size_t>(a)].offset);
      starts.push_back(std::move(x));
    }
    g.starts = distinct_starts(std::move(starts), coarse.info());
    if (g.starts.size() > static_cast<std::size_t>(spec.starts)) g.starts.resize(static_cast<std::size_t>(spec.starts));
    groups.push_back(std::move(g));
  }

  // Local stage: every start through the levels, in parallel. With refine and SLSQP, only the
  // refine_starts best of each global restart's starts at the first level go on (the others'
  // optima are worse there; the finer levels cost the most): two phases.
  struct Task {
    std::size_t group, index;
  };
  std::vector<Task> tasks;
  for (std::size_t gi = 0; gi < groups.size(); ++gi)
    for (std::size_t i = 0; i < groups[gi].starts.size(); ++i) tasks.push_back({gi, i});
  std::vector<opt::Trace> traces(tasks.size(), opt::Trace(fine.info()));
  std::vector<std::vector<OnlineStudyResult::Stage>> stage_rows(tasks.size());
  std::vector<int> slsqp_evals(tasks.size(), 0);
  const bool local = spec.method != OnlineMethod::cmaes;
  const bool phases = local && levels.size() > 1;
  std::vector<std::vector<double>> results(tasks.size());  // each start's x after its levels so far
  std::vector<double> costs(tasks.size(), std::numeric_limits<double>::infinity());
  // Each finished start (or phase of a start) is logged whole (--resume takes it instead of
  // solving it again).
  const std::string start_key = study.name + "/online-nlp", refine_key = study.name + "/online-refine";
  auto run_levels = [&](std::size_t t, std::size_t l0, std::size_t l1, const std::string& key) {
    const Group& g = groups[tasks[t].group];
    const int restart_id = kNlpRestart + 100 * g.restart + static_cast<int>(tasks[t].index);
    if (ckpt) {
      if (const std::vector<unsigned char>* b = ckpt->blob(key, restart_id)) {
        StartRecord r;
        if (decode(*b, fine.info(), r)) {
          if (r.trace.size() > 0) traces[t] = std::move(r.trace);
          stage_rows[t].insert(stage_rows[t].end(), r.stages.begin(), r.stages.end());
          slsqp_evals[t] += r.slsqp_evaluations;
          results[t] = std::move(r.x);
          costs[t] = r.feasible ? r.cost : std::numeric_limits<double>::infinity();
          return;
        }
      }
    }
    StartRecord rec;
    std::vector<double> x = l0 == 0 ? g.starts[tasks[t].index] : results[t];
    for (std::size_t l = l0; l < l1; ++l) {
      const opt::OnlineProblem& p = problems[l];
      if (l > 0) {
        const AxisPathBasis& from = problems[l - 1].basis();
        std::vector<double> lifted;
        const std::size_t k0 = static_cast<std::size_t>(from.knots());
        for (std::size_t v = 0; v < study.active.size(); ++v) {
          const double half = 0.5 * design.legs[static_cast<std::size_t>(study.active[v])].stroke;
          const std::vector<double> part =
              lift_axis_values(from, std::span<const double>(x).subspan(v * k0, k0), p.basis(), -half, half);
          lifted.insert(lifted.end(), part.begin(), part.end());
        }
        x = std::move(lifted);
      }
      const bool last = l + 1 == levels.size();
      if (!local) {
        if (last) {
          rec.trace = opt::evaluate_points(p, x);
          for (auto& r : rec.trace.restart) r = restart_id;
        }
        continue;
      }
      opt::OnlineNlpSettings ns = nlp_settings(spec, base);
      // From the coarser level's optimum (refine): the finer path moves little from it, and
      // SLSQP's first steps (its Hessian model still the identity) stay where its model holds.
      // Measured on the 3(P)RRR study, 7 -> 13 -> 25 values per axis: 46 s against 106 s with
      // the first level's region, the same optimum (2.0649 N m).
      if (l > 0) ns.trust *= 0.1;
      ns.progress = local_progress(g.restart, "SLSQP at " + std::to_string(p.settings().knots) + " values per axis, start " +
                                                  std::to_string(tasks[t].index + 1) + " of restart " +
                                                  std::to_string(g.restart + 1));
      opt::Trace level_trace(p.info());
      const opt::OnlineNlpResult r = opt::solve_online_nlp(p, x, ns, last ? &level_trace : nullptr, restart_id);
      if (last) rec.trace = std::move(level_trace);
      rec.stages.push_back({"nlp", p.settings().knots, static_cast<std::int64_t>(tasks[t].index), r.value_evaluations,
                            r.evaluations, r.feasible ? r.cost : nan});
      rec.slsqp_evaluations += r.evaluations;
      rec.cost = r.cost;
      rec.feasible = r.feasible;
      x = r.x;
    }
    rec.x = x;
    if (ckpt && !(base.stop && base.stop->load())) ckpt->append_blob(key, restart_id, encode(rec));
    if (rec.trace.size() > 0) traces[t] = rec.trace;
    stage_rows[t].insert(stage_rows[t].end(), rec.stages.begin(), rec.stages.end());
    slsqp_evals[t] += rec.slsqp_evaluations;
    results[t] = std::move(rec.x);
    costs[t] = rec.feasible ? rec.cost : std::numeric_limits<double>::infinity();
  };
  const std::size_t first_end = phases ? 1 : levels.size();
  oneapi::tbb::parallel_for(std::size_t{0}, tasks.size(), [&](std::size_t t) { run_levels(t, 0, first_end, start_key); });
  if (phases && !(base.stop && base.stop->load())) {
    // Per global restart (the same choice whether a process runs every restart or a shard
    // one), its best starts at the first level, lowest cost first, ties by start number.
    std::vector<std::size_t> chosen;
    for (std::size_t gi = 0; gi < groups.size(); ++gi) {
      std::vector<std::size_t> mine;
      for (std::size_t t = 0; t < tasks.size(); ++t)
        if (tasks[t].group == gi && std::isfinite(costs[t])) mine.push_back(t);
      std::stable_sort(mine.begin(), mine.end(), [&](std::size_t a, std::size_t b) { return costs[a] < costs[b]; });
      if (mine.size() > static_cast<std::size_t>(spec.refine_starts)) mine.resize(static_cast<std::size_t>(spec.refine_starts));
      chosen.insert(chosen.end(), mine.begin(), mine.end());
    }
    oneapi::tbb::parallel_for(std::size_t{0}, chosen.size(),
                              [&](std::size_t c) { run_levels(chosen[c], 1, levels.size(), refine_key); });
  }
  if (base.stop && base.stop->load()) {
    out.stopped = true;
    return out;
  }
  std::size_t t = 0;
  for (std::size_t gi = 0; gi < groups.size(); ++gi) {
    Group& g = groups[gi];
    if (g.stage) out.stages.push_back(*g.stage);
    for (opt::RestartSummary rs : g.summary) {
      rs.first_row = out.run.trace.size();
      out.run.restarts.push_back(rs);
    }
    out.run.trace.append(g.global);
    if (g.restart == 0 && !global_at_fine) {
      // The offline optimum at the finest level: the search is never worse than offline.
      const opt::Trace row = opt::evaluate_points(fine, fine.start());
      out.run.trace.append(row);
    }
    for (std::size_t i = 0; i < g.starts.size(); ++i, ++t) {
      opt::RestartSummary rs;
      rs.restart = kNlpRestart + 100 * g.restart + static_cast<int>(i);
      rs.seed = 0;
      rs.first_row = out.run.trace.size();
      rs.evaluations = traces[t].size();
      rs.generations = slsqp_evals[t];
      rs.converged = true;
      out.run.trace.append(traces[t]);
      out.run.restarts.push_back(rs);
      for (auto& st : stage_rows[t]) out.stages.push_back(st);
    }
  }
  if (front) {
    // The trade-off: from the best row in the first objective (A), SLSQP on the second alone (B),
    // then the first minimised with the second bounded by epsilon, front_points values evenly
    // between B's and A's, each warm-started by the last: an epsilon-constraint sweep. Every
    // point is an ordinary evaluation in the trace; the front is the trace's non-dominated rows.
    auto best_in = [&](std::size_t j) {
      std::size_t best = opt::npos;
      for (std::size_t r = 0; r < out.run.trace.size(); ++r)
        if (opt::usable(out.run.trace, r) && (best == opt::npos || out.run.trace.f_row(r)[j] < out.run.trace.f_row(best)[j]))
          best = r;
      return best;
    };
    const std::size_t a = best_in(0);
    if (a != opt::npos) {
      int id = kNlpRestart + 9900;
      // Each solve of the sweep is logged whole like the starts (--resume takes it, and its
      // result starts the next solve).
      const std::string front_key = study.name + "/online-front";
      auto solve = [&](std::span<const double> x0, std::size_t objective, std::optional<std::pair<opt::OnlineCost, double>> bound) {
        opt::RestartSummary rs;
        rs.restart = id;
        rs.seed = 0;
        rs.first_row = out.run.trace.size();
        rs.converged = true;
        StartRecord rec;
        const std::vector<unsigned char>* logged = ckpt ? ckpt->blob(front_key, id) : nullptr;
        if (logged && decode(*logged, fine.info(), rec)) {
          out.run.trace.append(rec.trace);
        } else {
          opt::OnlineNlpSettings ns = nlp_settings(spec, base);
          ns.objective = objective;
          ns.bound = bound;
          ns.progress = local_progress(0, "SLSQP for the front, solve " + std::to_string(id - kNlpRestart - 9900 + 1));
          const opt::OnlineNlpResult r = opt::solve_online_nlp(fine, x0, ns, &out.run.trace, id);
          rec.slsqp_evaluations = r.evaluations;
          rec.x = r.x;
          rec.cost = r.cost;
          rec.feasible = r.feasible;
          rec.stages.push_back({"front", fine.settings().knots, id - kNlpRestart - 9900,
                                static_cast<std::int64_t>(out.run.trace.size() - rs.first_row), r.evaluations,
                                r.feasible ? r.cost : nan});
          if (ckpt && !(base.stop && base.stop->load())) {
            rec.trace = out.run.trace.slice(rs.first_row, out.run.trace.size() - rs.first_row);
            ckpt->append_blob(front_key, id, encode(rec));
          }
        }
        ++id;
        rs.evaluations = out.run.trace.size() - rs.first_row;
        rs.generations = rec.slsqp_evaluations;
        out.run.restarts.push_back(rs);
        for (const auto& st : rec.stages) out.stages.push_back(st);
        return rec;
      };
      const std::vector<double> xa(out.run.trace.x_row(a).begin(), out.run.trace.x_row(a).end());
      const double hi = out.run.trace.f_row(a)[1];
      (void)solve(xa, 1, std::nullopt);
      const std::size_t b = best_in(1);
      const double lo = out.run.trace.f_row(b)[1];
      std::vector<double> x = xa;
      const opt::OnlineCost second = fine.settings().costs[1];
      for (int j = 1; j <= spec.front_points && hi > lo; ++j) {
        const double eps = hi - (hi - lo) * static_cast<double>(j) / static_cast<double>(spec.front_points + 1);
        const StartRecord r = solve(x, 0, std::make_pair(second, eps));
        if (r.feasible) x = r.x;
      }
    }
    if (base.stop && base.stop->load()) {
      out.stopped = true;
      return out;
    }
  }
  opt::select_results(fine.info(), out.run);
  return out;
}

// The parts of the online record that follow from its trace: counts, optimum with its series,
// and the offline start evaluated with constant axes.
void finish_online(const opt::OnlineProblem& online, const OptimiseStudyResult& s, opt::RunResult& run,
                   OnlineStudyResult& o) {
  o.info = online.info();
  o.trace = std::move(run.trace);
  o.restarts = std::move(run.restarts);
  o.feasible_count = 0;
  for (std::size_t r = 0; r < o.trace.size(); ++r) o.feasible_count += opt::usable(o.trace, r) ? 1 : 0;
  o.optimum.reset();
  o.front.assign(run.front.begin(), run.front.end());
  if (run.best == opt::npos && !run.front.empty()) {
    // A front: the optimum reported beside it is its member best in the first objective.
    run.best = run.front.front();
    for (const std::size_t r : run.front)
      if (o.trace.f_row(r)[0] < o.trace.f_row(run.best)[0]) run.best = r;
  }
  if (run.best != opt::npos) {
    const auto x = o.trace.x_row(run.best);
    OnlineStudyResult::Optimum m;
    OnlineSeries series;
    const OnlineMetrics metrics = online.metrics(x, &series);
    const auto k = static_cast<std::size_t>(o.knots);
    m.control.assign(3 * k, 0.0);
    for (std::size_t i = 0; i < 3; ++i)
      for (std::size_t j = 0; j < k; ++j) m.control[i * k + j] = online.design().legs[i].offset;
    for (std::size_t v = 0; v < online.active().size(); ++v) {
      const auto axis = static_cast<std::size_t>(online.active()[v]);
      for (std::size_t j = 0; j < k; ++j) m.control[axis * k + j] = x[v * k + j];
    }
    OptimisedDesign& d = m.design;
    d = *s.optimum;
    d.row = static_cast<std::int64_t>(run.best);
    d.x.assign(x.begin(), x.end());
    const auto f = o.trace.f_row(run.best);
    d.objectives.assign(f.begin(), f.end());
    for (std::size_t i = 0; i < 3; ++i) d.offsets[i] = m.control[i * k];  // s at t = 0 (the path is clamped)
    d.metrics = metrics.design;
    d.series = TorqueSeries{};
    m.series = std::move(series);
    m.time.assign(online.trajectory().t.begin(),
                  online.trajectory().t.begin() + static_cast<std::ptrdiff_t>(m.series.tau.size()));
    m.peak_force = metrics.peak_force;
    m.peak_axis_speed = metrics.peak_axis_speed;
    m.peak_axis_acceleration = metrics.peak_axis_acceleration;
    o.optimum = std::move(m);
  }
  OnlineStudyResult::Offline f;
  f.design = *s.optimum;
  f.design.series = TorqueSeries{};
  OnlineSeries constant;
  const OnlineMetrics m0 = online.metrics(online.start(), &constant);
  f.tau = std::move(constant.tau);
  f.max_torque = m0.design.peak_torque;
  o.offline = std::move(f);
}

// [study.online] codesign: an outer CMA-ES over the design problem's variables whose every
// evaluation is the online search (SLSQP from constant paths) of that design. Starts from the
// offline optimum; the result is never worse than the online optimum with the offline optimum's
// dimensions (the baseline): when the outer search finds nothing better, that is what is kept.
std::optional<OnlineStudyResult::CoDesign> run_codesign(const opt::DesignProblem& problem, const OptimiseStudyResult& s,
                                                        const OnlineStudyResult& rec, const opt::DriverSettings& base,
                                                        const std::function<void(const opt::Progress&)>& progress) {
  const OnlineSpec& spec = *problem.study().online;
  const opt::OnlineNlpSettings ns = nlp_settings(spec, base);
  const opt::OnlineSettings settings = online_settings(problem.study(), 0, true);
  const opt::CoDesignProblem cp(problem, settings, ns);
  opt::DriverSettings ds = base;
  ds.algorithm = OptimiseAlgorithm::cmaes;
  ds.population = spec.codesign_population;
  ds.generations = spec.codesign_generations;
  ds.budget = 0;
  ds.first_restart = 0;
  ds.restarts = 1;
  ds.initial = {s.optimum->x};
  ds.progress = progress;
  opt::RunResult r = opt::optimise(cp, ds);
  if (r.stopped) return std::nullopt;
  OnlineStudyResult::CoDesign c;
  c.info = cp.info();
  c.trace = std::move(r.trace);
  c.restarts = std::move(r.restarts);
  const opt::OnlineProblem base_problem = online_problem(problem, s);
  const std::size_t k = static_cast<std::size_t>(spec.knots);
  const auto active_part = [&](const std::vector<double>& control) {
    std::vector<double> x;
    for (const int a : problem.study().active)
      x.insert(x.end(), control.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(a) * k),
               control.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(a + 1) * k));
    return x;
  };
  c.baseline_cost = opt::cost_value(base_problem.metrics(active_part(rec.optimum->control)), settings.costs[0]);
  c.x = s.optimum->x;
  c.control = rec.optimum->control;
  c.mode = rec.mode;
  c.cost = c.baseline_cost;
  c.improved = false;
  if (r.best != opt::npos && opt::usable(c.trace, r.best) && c.trace.f_row(r.best)[0] < c.baseline_cost) {
    const std::vector<double> x(c.trace.x_row(r.best).begin(), c.trace.x_row(r.best).end());
    std::vector<double> control;
    double cost = 0.0;
    WorkingMode mode;
    if (cp.solve(x, control, cost, mode)) {
      // Re-evaluated by the ordinary evaluation from the control values kept.
      const opt::OnlineProblem p = cp.online(x, mode);
      const double again = opt::cost_value(p.metrics(control), settings.costs[0]);
      if (p.metrics(control).feasible() && again < c.baseline_cost) {
        c.x = x;
        c.mode = mode.bits;
        c.cost = again;
        c.improved = true;
        const Design d = problem.design(x);
        c.control.assign(3 * k, 0.0);
        for (std::size_t i = 0; i < 3; ++i)
          for (std::size_t j = 0; j < k; ++j) c.control[i * k + j] = d.legs[i].offset;
        for (std::size_t v = 0; v < problem.study().active.size(); ++v) {
          const auto axis = static_cast<std::size_t>(problem.study().active[v]);
          for (std::size_t j = 0; j < k; ++j) c.control[axis * k + j] = control[v * k + j];
        }
      }
    }
  }
  return c;
}

std::string codesign_line(const opt::DesignProblem& problem, const std::string& name, const OnlineStudyResult::CoDesign& c) {
  std::string dims;
  const opt::ProblemInfo& info = problem.info();
  for (std::size_t j = 0; j < info.dimension(); ++j)
    dims += (j ? ", " : "") + info.variables[j] + " " + fmt(c.x[j], "%.4f");
  return "study '" + name + "' codesign: online " + fmt(c.baseline_cost, "%.4f") + " with the offline optimum's dimensions -> " +
         fmt(c.cost, "%.4f") + (c.improved ? " with " + dims : " (no better design found)") + ", " +
         std::to_string(c.trace.size()) + " outer evaluations";
}

std::string online_line(const OptimiseStudyResult& s) {
  const std::string head = "study '" + s.name + "' online: ";
  const OnlineStudyResult& o = *s.online;
  if (!o.start_reason.empty()) return head + "not run (" + o.start_reason + ")";
  const std::string evals = std::to_string(o.trace.size()) + " evaluations";
  if (!o.optimum) return head + "no feasible design found in " + evals;
  const double on = o.max_torque(), off = o.offline_max_torque;
  std::string line = head + "offline " + fmt(off, "%.4f") + " -> online " + fmt(on, "%.4f") + " N m";
  if (off != 0.0) line += " (" + fmt(100.0 * (on - off) / std::abs(off), "%+.2f") + "%)";
  return line + ", peak |F| " + fmt(o.optimum->peak_force, "%.3g") + " N, |sdot| " +
         fmt(o.optimum->peak_axis_speed, "%.3g") + " m/s, |sddot| " + fmt(o.optimum->peak_axis_acceleration, "%.3g") +
         " m/s^2, " + evals;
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

namespace {

// An online study's axis paths are judged at the trajectory's samples only: with fewer samples
// on a knot interval than the degree + 1 coefficients of its polynomial, control values move
// the path between the samples where no limit and no torque is checked, and the search finds
// optima there that the motion does not have (at 5 Hz, 12 values per axis reported -47 %).
void check_online_sampling(const Job& job, const std::vector<SampledTrajectory>& trajectories) {
  for (std::size_t i = 0; i < job.studies.size(); ++i) {
    const StudySpec& study = job.studies[i];
    if (study.strategy != StudyStrategy::online || !study.online || study.trajectories.empty()) continue;
    const SampledTrajectory& traj = trajectories.at(static_cast<std::size_t>(study.trajectories.front()));
    if (fewest_samples_per_knot_span(study.online->knots, traj.t) >= kMinSamplesPerKnotSpan) continue;
    const int most = most_axis_knots(traj.t);
    const std::string on = "trajectory '" + traj.name + "' of " + std::to_string(traj.size()) + " samples, at least " +
                           std::to_string(kMinSamplesPerKnotSpan) + " samples on every knot interval";
    const std::string expected =
        most >= kMinOnlineKnots ? "at most " + std::to_string(most) + " control values per axis path on " + on +
                                      " (raise the trajectory's rate or lower knots)"
                                : "a finer trajectory: " + on + " (raise its rate)";
    throw JobError(job.file.string(), "study[" + std::to_string(i) + "].online.knots", expected,
                   std::to_string(study.online->knots));
  }
}

}  // namespace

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

  OptimiseRunReport report;
  std::error_code exists_ec;
  if (o.resume && std::filesystem::exists(out, exists_ec)) {
    report.already_complete = true;
    report.written = out;
    return report;
  }
  const auto trajectories = sample_trajectories(job);
  check_online_sampling(job, trajectories);
  const cli::WorkspaceExtension workspace;
  OptimiseFile file;
  file.job_file = job.file.string();
  file.job_text = job.text;
  file.job_hash = job_hash(job.text);
  if (sharded) file.shard = std::to_string(o.shard_k) + "/" + std::to_string(o.shard_n);
  // The log of this run's evaluations, per generation (storage/optimise_checkpoint.hpp): kept
  // when the run stops or fails, removed once the output is committed.
  const std::filesystem::path ckpt_path = std::filesystem::path(out.string() + ".ckpt");
  std::unique_ptr<OptimiseCheckpoint> ckpt;
  try {
    ckpt = std::make_unique<OptimiseCheckpoint>(ckpt_path, file.job_hash, file.shard, o.resume);
  } catch (const std::invalid_argument& e) {
    throw OptimiseUsageError(e.what());
  }
  report.replayed = ckpt->replayable_rows();
  // The settings of one search stage, with its replay and record hooks.
  auto staged = [&](opt::DriverSettings d, const std::string& stage) {
    OptimiseCheckpoint* c = ckpt.get();
    d.replay = [c, stage](int restart, const opt::ProblemInfo& info) { return c->rows(stage, restart, info); };
    d.record = [c, stage](int restart, const opt::Trace& t, std::size_t first, std::size_t n) {
      c->append(stage, restart, t, first, n);
    };
    return d;
  };
  auto stopped = [&] {
    ckpt->sync();
    report.stopped = true;
    report.checkpoint = ckpt_path;
    return report;
  };
  const auto t0 = std::chrono::steady_clock::now();
  std::mutex progress_mutex;
  // The studies are independent (each seeded, each with its own stages in the checkpoint): they
  // run side by side, each in its own task arena isolation so that a thread waiting in one
  // study's parallel loop takes only that study's work, and are gathered in job order.
  struct StudyRun {
    OptimiseStudyResult study;
    std::vector<std::string> lines;
    std::uint64_t evaluations = 0, grid_evaluations = 0, online_evaluations = 0;
    bool stopped = false;
  };
  auto halted = [](StudyRun r) {
    r.stopped = true;
    return r;
  };
  auto run_study = [&](const int index) -> StudyRun {
    StudyRun done;
    OptimiseStudyResult& s = done.study;
    const StudySpec& spec = job.studies[static_cast<std::size_t>(index)];
    const opt::DesignProblem problem(job, index, trajectories, &workspace);
    s.name = spec.name;
    s.order = index;
    s.trajectory = job.trajectories[static_cast<std::size_t>(problem.trajectory_index())].name;
    s.spec = *spec.optimise;
    s.buildable = spec.buildable;
    if (o.seed) s.spec.seed = *o.seed;

    opt::DriverSettings settings;
    settings.algorithm = s.spec.algorithm;
    settings.population = s.spec.population;
    settings.generations = s.spec.generations;
    settings.budget = s.spec.budget;
    settings.seed = s.spec.seed;
    settings.ftol = s.spec.ftol;
    settings.xtol = s.spec.xtol;
    // A shard runs restart K-1 of N. An online study's shard runs its whole offline stage (every
    // restart, so each shard starts the online search from the same offline optimum as one
    // process) and online restart K-1.
    const bool online = spec.strategy == StudyStrategy::online;
    settings.first_restart = sharded && !online ? o.shard_k - 1 : 0;
    settings.restarts = sharded ? (online ? o.shard_n : 1) : s.spec.restarts;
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
      done.grid_evaluations += grid.size();
      for (std::size_t r = 0; r < grid.size(); ++r) s.grid_feasible += opt::usable(grid, r) ? 1 : 0;
      const std::size_t k = s.spec.start_designs > 0 ? static_cast<std::size_t>(s.spec.start_designs)
                                                     : static_cast<std::size_t>(std::max(1, s.spec.population / 4));
      for (const std::size_t r : opt::best_rows(problem.info(), grid, k)) {
        settings.initial.emplace_back(grid.x_row(r).begin(), grid.x_row(r).end());
        OptimisedDesign d = describe_design(problem, grid.x_row(r), grid.f_row(r), static_cast<std::int64_t>(grid_index[r]), false);
        s.grid_best.push_back(std::move(d));
      }
    }
    opt::RunResult run = opt::optimise(problem, staged(settings, spec.name + "/offline"));
    if (run.stopped) return halted(std::move(done));
    done.evaluations += run.trace.size();
    finish(problem, run, s);
    done.lines.push_back(describe_result(s));
    s.strategy = spec.strategy;
    if (online) {
      OnlineStudyResult rec = online_header(problem, s);
      std::string codesign_text;
      rec.first_restart = sharded ? o.shard_k - 1 : 0;
      rec.restart_count = sharded ? 1 : s.spec.restarts;
      if (s.optimum) {
        const opt::OnlineProblem online_search = online_problem(problem, s);
        std::function<void(const opt::Progress&)> progress;
        if (o.progress) {
          progress = [&](const opt::Progress& p) {
            std::lock_guard lock(progress_mutex);
            o.progress(spec.name + " (online)", p);
          };
        }
        OnlineSearch search = run_online_search(problem, s, staged(settings, spec.name + "/online"), rec.first_restart,
                                                rec.restart_count, progress, ckpt.get());
        if (search.stopped) return halted(std::move(done));
        for (const auto& st : search.stages) done.online_evaluations += static_cast<std::size_t>(st.evaluations);
        rec.stages = std::move(search.stages);
        finish_online(online_search, s, search.run, rec);
        if (spec.online->codesign && rec.optimum && (!sharded || o.shard_k == 1)) {
          std::function<void(const opt::Progress&)> cprogress;
          if (o.progress) {
            cprogress = [&](const opt::Progress& p) {
              std::lock_guard lock(progress_mutex);
              o.progress(spec.name + " (codesign)", p);
            };
          }
          rec.codesign = run_codesign(problem, s, rec, staged(settings, spec.name + "/codesign"), cprogress);
          if (!rec.codesign) return halted(std::move(done));
          codesign_text = codesign_line(problem, spec.name, *rec.codesign);
        }
      } else {
        // Not run: the variables and bounds still describe the search it would have been.
        const opt::OnlineProblem shape(problem.design(problem.info().lower), WorkingMode{0}, problem.trajectory(),
                                       spec.active, spec.limits, online_settings(spec));
        rec.info = shape.info();
        rec.trace = opt::Trace(rec.info);
      }
      s.online = std::move(rec);
      done.lines.push_back(online_line(s));
      if (!codesign_text.empty()) done.lines.push_back(codesign_text);
    }
    return done;
  };
  // Longest first (each thread takes the next study when it is free): online studies before
  // offline ones, more control values (active axes x knots) first, then the larger evaluation
  // budget. The order only schedules; the results are gathered in job order.
  auto weight = [&](int index) {
    const StudySpec& spec = job.studies[static_cast<std::size_t>(index)];
    const OptimiseSpec& os = *spec.optimise;
    const double offline = static_cast<double>(os.population) * os.generations * std::max(os.restarts, 1);
    const double online = spec.strategy == StudyStrategy::online && spec.online
                              ? static_cast<double>(spec.active.size()) * spec.online->knots
                              : 0.0;
    return std::pair{online, offline};
  };
  std::vector<std::size_t> order(chosen.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t x, std::size_t y) { return weight(chosen[x]) > weight(chosen[y]); });
  std::vector<StudyRun> runs(chosen.size());
  std::atomic<std::size_t> next{0};  // each task takes the next study in that order
  oneapi::tbb::parallel_for(
      std::size_t{0}, order.size(),
      [&](std::size_t) {
        const std::size_t i = order[next.fetch_add(1)];
        oneapi::tbb::this_task_arena::isolate([&] { runs[i] = run_study(chosen[i]); });
      },
      oneapi::tbb::simple_partitioner{});
  for (StudyRun& r : runs) {
    if (r.stopped) return stopped();
    report.evaluations += r.evaluations;
    report.grid_evaluations += r.grid_evaluations;
    report.online_evaluations += r.online_evaluations;
    for (std::string& line : r.lines) report.lines.push_back(std::move(line));
    file.studies.push_back(std::move(r.study));
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  write_optimise_file(out, file);
  ckpt->remove();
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
    for (int k = 1; k <= n; ++k) {
      const OptimiseFile& f = files[by_k[k]];
      if (f.studies.size() != first.studies.size() || f.studies[si].name != s.name)
        throw OptimiseUsageError("merge: shard " + f.shard + " holds other studies than shard 1/" + std::to_string(n));
    }
    if (s.strategy == StudyStrategy::online) {
      // Every shard ran the whole offline stage (the same, deterministically) and one online
      // restart: keep shard 1's offline part, concatenate the online traces.
      for (int k = 2; k <= n; ++k) {
        const OptimiseStudyResult& other = files[by_k[k]].studies[si];
        const bool same = same_bits(other.trace.x, s.trace.x) && same_bits(other.trace.f, s.trace.f) && other.online.has_value() &&
                          s.online.has_value() && other.optimum.has_value() == s.optimum.has_value() &&
                          (!s.optimum || same_bits(other.optimum->x, s.optimum->x));
        if (!same)
          throw OptimiseUsageError("merge: shard " + files[by_k[k]].shard + " of online study '" + s.name +
                                   "' ran another offline stage than shard 1/" + std::to_string(n));
      }
      if (!s.online) throw OptimiseUsageError("merge: online study '" + s.name + "' has no online group in shard 1");
      OnlineStudyResult& rec = *s.online;
      rec.first_restart = 0;
      rec.restart_count = n;
      if (s.optimum) {
        const opt::OnlineProblem online_search = online_problem(problem, s);
        opt::RunResult run;
        run.trace = opt::Trace(online_search.info());
        rec.stages.clear();
        for (int k = 1; k <= n; ++k) {
          const OnlineStudyResult& part = *files[by_k[k]].studies[si].online;
          rec.stages.insert(rec.stages.end(), part.stages.begin(), part.stages.end());
          for (opt::RestartSummary r : part.restarts) {
            r.first_row = run.trace.size() + r.first_row;
            run.restarts.push_back(r);
          }
          run.trace.append(part.trace);
        }
        opt::select_results(online_search.info(), run);
        finish_online(online_search, s, run, rec);
      }
      merged.studies.push_back(std::move(s));
      continue;
    }
    opt::RunResult run;
    run.trace = opt::Trace(problem.info());
    for (int k = 1; k <= n; ++k) {
      const OptimiseFile& f = files[by_k[k]];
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
