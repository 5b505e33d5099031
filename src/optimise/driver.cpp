#include "optimise/driver.hpp"

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <mutex>
#include <nlopt.hpp>
#include <random>
#include <stdexcept>

#include "optimise/pagmo_bridge.hpp"

namespace pkmx::opt {

namespace {

using vector_double = std::vector<double>;

// Records one restart's evaluations in call order and answers with the penalised objectives.
// Used from one thread at a time (the restart's); batches fan out inside evaluate_rows.
class Recorder final : public pagmo_bridge::Fitness {
 public:
  Recorder(const Problem& problem, int restart, const DriverSettings& s)
      : problem_(problem), info_(problem.info()), trace_(info_), restart_(restart), settings_(s) {
    if (s.replay) replay_ = s.replay(restart, info_);
  }

  const ProblemInfo& info() const { return info_; }
  Trace& trace() { return trace_; }
  void set_generation(int g) { generation_ = g; }

  // Evaluates n points (row-major) as new rows (the replayed ones from the log); returns the
  // first row.
  std::size_t add(const double* x, std::size_t n) {
    const std::size_t first = trace_.grow(n);
    const std::size_t d = info_.dimension();
    std::copy(x, x + n * d, trace_.x.begin() + static_cast<std::ptrdiff_t>(first * d));
    std::size_t r = first;
    for (; replay_ && r < first + n && r < replay_->size(); ++r) {
      // evaluate_rows' clipping, then the logged row if its point is this one bit for bit.
      double* xr = trace_.x.data() + r * d;
      for (std::size_t i = 0; i < d; ++i) xr[i] = std::clamp(xr[i], info_.lower[i], info_.upper[i]);
      const auto logged = replay_->x_row(r);
      if (std::memcmp(logged.data(), xr, d * sizeof(double)) != 0) {
        replay_ = nullptr;
        break;
      }
      std::copy_n(replay_->f.begin() + static_cast<std::ptrdiff_t>(r * trace_.objectives), trace_.objectives,
                  trace_.f.begin() + static_cast<std::ptrdiff_t>(r * trace_.objectives));
      std::copy_n(replay_->extra.begin() + static_cast<std::ptrdiff_t>(r * trace_.extras), trace_.extras,
                  trace_.extra.begin() + static_cast<std::ptrdiff_t>(r * trace_.extras));
      trace_.violation[r] = replay_->violation[r];
      trace_.status[r] = replay_->status[r];
    }
    if (replay_ && r >= replay_->size()) replay_ = nullptr;  // the log is used up: evaluate from here on
    if (r > first) replayed_ = r;  // the replayed rows are a prefix of the restart's: already logged
    for (std::size_t k = first; k < first + n; ++k) {
      trace_.generation[k] = generation_;
      trace_.restart[k] = restart_;
    }
    if (r < first + n) evaluate_rows(problem_, trace_, r, first + n - r);
    return first;
  }

  // The rows not logged (nor replayed) yet go to the checkpoint; none once a stop is requested:
  // an evaluation that is itself a search (the online co-design's inner SLSQP) ends early on a
  // stop, so the generation's rows may not be what an uninterrupted run computes; --resume
  // evaluates them again.
  void record() {
    if (settings_.stop && settings_.stop->load()) return;
    const std::size_t from = std::max(recorded_, replayed_);
    if (settings_.record && trace_.size() > from) settings_.record(restart_, trace_, from, trace_.size() - from);
    recorded_ = trace_.size();
  }

  void penalised_into(std::size_t row, vector_double& out) const {
    for (std::size_t j = 0; j < info_.objective_count(); ++j) out.push_back(penalised(info_, trace_, row, j));
  }

  vector_double fitness(const vector_double& x) override {
    const std::size_t row = add(x.data(), 1);
    vector_double f;
    penalised_into(row, f);
    return f;
  }

  vector_double batch_fitness(const vector_double& dvs) override {
    const std::size_t n = dvs.size() / info_.dimension();
    const std::size_t first = add(dvs.data(), n);
    vector_double f;
    f.reserve(n * info_.objective_count());
    for (std::size_t r = first; r < first + n; ++r) penalised_into(r, f);
    return f;
  }

 private:
  const Problem& problem_;
  const ProblemInfo& info_;
  Trace trace_;
  int restart_ = 0;
  int generation_ = 0;
  const DriverSettings& settings_;
  const Trace* replay_ = nullptr;
  std::size_t recorded_ = 0;  // rows [0, recorded_) went to record()
  std::size_t replayed_ = 0;  // rows [0, replayed_) came from the log
};

std::uint64_t splitmix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

pagmo_bridge::Algorithm bridge_algorithm(OptimiseAlgorithm a) {
  switch (a) {
    case OptimiseAlgorithm::cmaes: return pagmo_bridge::Algorithm::cmaes;
    case OptimiseAlgorithm::xnes: return pagmo_bridge::Algorithm::xnes;
    case OptimiseAlgorithm::sade: return pagmo_bridge::Algorithm::sade;
    case OptimiseAlgorithm::pso: return pagmo_bridge::Algorithm::pso;
    case OptimiseAlgorithm::nsga2: return pagmo_bridge::Algorithm::nsga2;
    case OptimiseAlgorithm::moead: return pagmo_bridge::Algorithm::moead;
    case OptimiseAlgorithm::nelder_mead: break;
  }
  throw std::logic_error("bridge_algorithm: not a pagmo algorithm");
}

// Shared between the restarts of a run: evaluation count, best so far, progress callback.
struct RunState {
  const DriverSettings& settings;
  std::mutex mutex;
  std::uint64_t evaluations = 0;
  double best = std::numeric_limits<double>::infinity();
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();

  void report(int restart, int generation, std::uint64_t new_evaluations, double restart_best) {
    std::lock_guard lock(mutex);
    evaluations += new_evaluations;
    best = std::min(best, restart_best);
    if (settings.progress)
      settings.progress(Progress{restart, generation, evaluations, best,
                                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), {}});
  }
};

bool stop_requested(const DriverSettings& s) { return s.stop && s.stop->load(); }

struct RestartRun {
  Trace trace;
  RestartSummary summary;
};

double best_value(const Recorder& rec, const Trace& trace, std::size_t first) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t r = first; r < trace.size(); ++r) best = std::min(best, penalised(rec.info(), trace, r, 0));
  return best;
}

bool converged(const ProblemInfo& info, const pagmo_bridge::Evolution& pop, double ftol, double xtol) {
  if (pop.xs().empty()) return false;
  double fmin = pop.fs()[0][0], fmax = fmin;
  for (const auto& f : pop.fs()) {
    fmin = std::min(fmin, f[0]);
    fmax = std::max(fmax, f[0]);
  }
  if (!(fmax - fmin <= ftol) || fmax >= kInfeasiblePenalty) return false;
  for (std::size_t i = 0; i < info.dimension(); ++i) {
    double lo = pop.xs()[0][i], hi = lo;
    for (const auto& x : pop.xs()) {
      lo = std::min(lo, x[i]);
      hi = std::max(hi, x[i]);
    }
    if (hi - lo > xtol * (info.upper[i] - info.lower[i])) return false;
  }
  return true;
}

RestartRun run_restart(const Problem& problem, const DriverSettings& s, int restart, RunState& state) {
  const ProblemInfo& info = problem.info();
  const std::size_t dim = info.dimension();
  const auto seed = derive_seed(s.seed, restart);
  Recorder rec(problem, restart, s);
  RestartSummary summary;
  summary.restart = restart;
  summary.seed = seed;

  // Initial population: the given individuals, then uniform random points (53-bit uniforms from
  // a 64-bit Mersenne Twister: the same numbers with every standard library).
  std::mt19937_64 rng(seed);
  const auto population = static_cast<std::size_t>(std::max(s.population, 1));
  std::vector<double> x0;
  for (const auto& x : s.initial) {
    if (x.size() != dim) throw std::invalid_argument("optimise: an initial individual has the wrong dimension");
    if (x0.size() / std::max<std::size_t>(dim, 1) >= population) break;
    x0.insert(x0.end(), x.begin(), x.end());
  }
  while (x0.size() < population * dim) {
    for (std::size_t i = 0; i < dim; ++i) {
      const double u = static_cast<double>(rng() >> 11) * 0x1.0p-53;
      x0.push_back(info.lower[i] + u * (info.upper[i] - info.lower[i]));
    }
  }
  rec.set_generation(0);
  rec.add(x0.data(), population);
  rec.record();
  state.report(restart, 0, population, best_value(rec, rec.trace(), 0));

  auto budget_left = [&] { return s.budget == 0 || rec.trace().size() < s.budget; };

  if (s.algorithm == OptimiseAlgorithm::nelder_mead) {
    // NLopt's Nelder-Mead (pagmo 2.18 in Debian is built without NLopt), from the best initial
    // point; each NLopt evaluation is one trace row, grouped into pseudo-generations of
    // `population` evaluations for the trace.
    std::size_t start = 0;
    for (std::size_t r = 1; r < rec.trace().size(); ++r)
      if (better_row(info, rec.trace(), r, start)) start = r;
    std::vector<double> x(rec.trace().x_row(start).begin(), rec.trace().x_row(start).end());
    std::uint64_t max_evals = static_cast<std::uint64_t>(s.generations) * population;
    if (s.budget) max_evals = s.budget > population ? s.budget - population : 0;
    if (max_evals > 0 && dim > 0) {
      struct Context {
        Recorder* rec;
        const DriverSettings* s;
        RunState* state;
        std::size_t population;
        int restart;
        nlopt::opt* opt;
      };
      nlopt::opt opt(nlopt::LN_NELDERMEAD, static_cast<unsigned>(dim));
      Context ctx{&rec, &s, &state, population, restart, &opt};
      opt.set_lower_bounds(info.lower);
      opt.set_upper_bounds(info.upper);
      std::vector<double> step(dim), xtol(dim);
      for (std::size_t i = 0; i < dim; ++i) {
        step[i] = 0.1 * (info.upper[i] - info.lower[i]);
        xtol[i] = s.xtol * (info.upper[i] - info.lower[i]);
      }
      opt.set_initial_step(step);
      opt.set_xtol_abs(xtol);
      opt.set_ftol_abs(s.ftol);
      opt.set_maxeval(static_cast<int>(std::min<std::uint64_t>(max_evals, 1u << 30)));
      opt.set_min_objective(
          [](unsigned n, const double* xv, double*, void* data) {
            auto* c = static_cast<Context*>(data);
            const std::size_t done = c->rec->trace().size() - c->population;
            const int generation = static_cast<int>(done / c->population) + 1;
            c->rec->set_generation(generation);
            const vector_double f = c->rec->fitness(vector_double(xv, xv + n));
            if ((done + 1) % c->population == 0) {
              c->rec->record();
              c->state->report(c->restart, generation, c->population, f[0]);
            }
            if (stop_requested(*c->s)) c->opt->force_stop();
            return f[0];
          },
          &ctx);
      double value = 0.0;
      try {
        const nlopt::result r = opt.optimize(x, value);
        summary.converged = r == nlopt::FTOL_REACHED || r == nlopt::XTOL_REACHED;
      } catch (const nlopt::forced_stop&) {
      } catch (const nlopt::roundoff_limited&) {
        summary.converged = true;
      }
      summary.generations = static_cast<int>((rec.trace().size() - population + population - 1) / population);
    }
  } else {
    pagmo_bridge::Evolution pop(bridge_algorithm(s.algorithm), static_cast<unsigned>(seed), population, info.lower,
                                info.upper, info.objective_count(), rec);
    for (std::size_t r = 0; r < population; ++r) {
      vector_double f;
      rec.penalised_into(r, f);
      pop.push_back(vector_double(rec.trace().x_row(r).begin(), rec.trace().x_row(r).end()), f);
    }
    for (int g = 1; g <= s.generations; ++g) {
      if (!budget_left() || stop_requested(s)) break;
      const std::size_t before = rec.trace().size();
      rec.set_generation(g);
      pop.evolve();
      rec.record();
      summary.generations = g;
      state.report(restart, g, rec.trace().size() - before, best_value(rec, rec.trace(), before));
      if (info.objective_count() == 1 && converged(info, pop, s.ftol, s.xtol)) {
        summary.converged = true;
        break;
      }
    }
  }
  rec.record();
  summary.evaluations = rec.trace().size();
  return {std::move(rec.trace()), summary};
}

}  // namespace

std::uint64_t derive_seed(std::uint64_t seed, int restart) {
  return splitmix64(splitmix64(seed) ^ static_cast<std::uint64_t>(restart)) & 0xFFFFFFFFULL;
}

void select_results(const ProblemInfo& info, RunResult& result) {
  result.best = npos;
  result.front.clear();
  if (info.objective_count() == 1) {
    const std::size_t b = best_row(info, result.trace);
    if (b != npos && usable(result.trace, b)) result.best = b;
  } else {
    std::vector<std::size_t> all(result.trace.size());
    for (std::size_t r = 0; r < all.size(); ++r) all[r] = r;
    result.front = non_dominated(info, result.trace, all);
  }
}

RunResult optimise(const Problem& problem, const DriverSettings& settings) {
  const ProblemInfo& info = problem.info();
  if (info.dimension() == 0) throw std::invalid_argument("optimise: the problem has no variables");
  if (settings.population < minimum_population(settings.algorithm)) {
    throw std::invalid_argument(std::string("optimise: ") + to_string(settings.algorithm) + " needs a population of at least " +
                                std::to_string(minimum_population(settings.algorithm)));
  }
  if (settings.algorithm == OptimiseAlgorithm::nsga2 && settings.population % 4 != 0)
    throw std::invalid_argument("optimise: nsga2 needs a population that is a multiple of 4");
  if (multi_objective(settings.algorithm) != (info.objective_count() > 1))
    throw std::invalid_argument(std::string("optimise: ") + to_string(settings.algorithm) +
                                (info.objective_count() > 1 ? " takes one objective" : " needs two or more objectives"));
  RunState state{settings, {}, 0, std::numeric_limits<double>::infinity()};
  std::vector<RestartRun> runs(static_cast<std::size_t>(std::max(settings.restarts, 0)));
  oneapi::tbb::parallel_for(std::size_t{0}, runs.size(), [&](std::size_t k) {
    runs[k] = run_restart(problem, settings, settings.first_restart + static_cast<int>(k), state);
  });
  RunResult result;
  result.trace = Trace(info);
  for (RestartRun& run : runs) {
    run.summary.first_row = result.trace.size();
    result.trace.append(run.trace);
    result.restarts.push_back(run.summary);
  }
  result.stopped = stop_requested(settings);
  select_results(info, result);
  return result;
}

}  // namespace pkmx::opt
