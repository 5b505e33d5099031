#include "optimise/problem.hpp"

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <type_traits>

namespace pkmx::opt {

std::size_t Trace::grow(std::size_t n) {
  const std::size_t first = size();
  x.resize((first + n) * dimension, 0.0);
  f.resize((first + n) * objectives, 0.0);
  extra.resize((first + n) * extras, 0.0);
  violation.resize(first + n, 0.0);
  status.resize(first + n, 0);
  generation.resize(first + n, 0);
  restart.resize(first + n, 0);
  return first;
}

Trace Trace::slice(std::size_t first, std::size_t n) const {
  Trace out;
  out.dimension = dimension;
  out.objectives = objectives;
  out.extras = extras;
  auto part = [&](const auto& v, std::size_t width) {
    using V = std::decay_t<decltype(v)>;
    return V(v.begin() + static_cast<std::ptrdiff_t>(first * width), v.begin() + static_cast<std::ptrdiff_t>((first + n) * width));
  };
  out.x = part(x, dimension);
  out.f = part(f, objectives);
  out.extra = part(extra, extras);
  out.violation = part(violation, 1);
  out.status = part(status, 1);
  out.generation = part(generation, 1);
  out.restart = part(restart, 1);
  return out;
}

void Trace::append(const Trace& other) {
  x.insert(x.end(), other.x.begin(), other.x.end());
  f.insert(f.end(), other.f.begin(), other.f.end());
  extra.insert(extra.end(), other.extra.begin(), other.extra.end());
  violation.insert(violation.end(), other.violation.begin(), other.violation.end());
  status.insert(status.end(), other.status.begin(), other.status.end());
  generation.insert(generation.end(), other.generation.begin(), other.generation.end());
  restart.insert(restart.end(), other.restart.begin(), other.restart.end());
}

void evaluate_rows(const Problem& problem, Trace& trace, std::size_t first, std::size_t n) {
  const ProblemInfo& info = problem.info();
  auto one = [&](std::size_t row) {
    double* x = trace.x.data() + row * trace.dimension;
    for (std::size_t i = 0; i < trace.dimension; ++i) x[i] = std::clamp(x[i], info.lower[i], info.upper[i]);
    const Outcome o = problem.evaluate({x, trace.dimension}, {trace.f.data() + row * trace.objectives, trace.objectives},
                                       {trace.extra.data() + row * trace.extras, trace.extras});
    trace.violation[row] = o.violation;
    trace.status[row] = o.status;
  };
  if (n == 1) {
    one(first);
    return;
  }
  oneapi::tbb::parallel_for(first, first + n, one);
}

Trace evaluate_points(const Problem& problem, std::span<const double> points) {
  Trace trace(problem.info());
  const std::size_t n = trace.dimension ? points.size() / trace.dimension : 0;
  trace.grow(n);
  std::copy(points.begin(), points.begin() + static_cast<std::ptrdiff_t>(n * trace.dimension), trace.x.begin());
  evaluate_rows(problem, trace, 0, n);
  return trace;
}

bool usable(const Trace& trace, std::size_t row) {
  if (trace.violation[row] != 0.0) return false;
  for (const double v : trace.f_row(row))
    if (!std::isfinite(v)) return false;
  return true;
}

double penalised(const ProblemInfo& info, const Trace& trace, std::size_t row, std::size_t objective) {
  if (!usable(trace, row)) {
    // A NaN objective of a feasible point still ranks behind every usable point.
    const double v = trace.violation[row];
    return kInfeasiblePenalty + (std::isfinite(v) ? v : kInfeasiblePenalty);
  }
  const double f = trace.f[row * trace.objectives + objective];
  return info.maximise[objective] ? -f : f;
}

bool better_row(const ProblemInfo& info, const Trace& trace, std::size_t a, std::size_t b) {
  return penalised(info, trace, a, 0) < penalised(info, trace, b, 0);
}

bool dominates(const ProblemInfo& info, const Trace& trace, std::size_t a, std::size_t b) {
  bool strictly = false;
  for (std::size_t j = 0; j < trace.objectives; ++j) {
    const double fa = penalised(info, trace, a, j), fb = penalised(info, trace, b, j);
    if (fa > fb) return false;
    if (fa < fb) strictly = true;
  }
  return strictly;
}

std::vector<std::size_t> non_dominated(const ProblemInfo& info, const Trace& trace,
                                       std::span<const std::size_t> rows) {
  // Sorted lexicographically by penalised objectives (ties: row order), a row can only be
  // dominated by rows before it, and only by members of the front built so far.
  std::vector<std::size_t> order;
  for (const std::size_t r : rows)
    if (usable(trace, r)) order.push_back(r);
  auto key_less = [&](std::size_t a, std::size_t b) {
    for (std::size_t j = 0; j < trace.objectives; ++j) {
      const double fa = penalised(info, trace, a, j), fb = penalised(info, trace, b, j);
      if (fa != fb) return fa < fb;
    }
    return a < b;
  };
  std::sort(order.begin(), order.end(), key_less);
  std::vector<std::size_t> front;
  for (const std::size_t r : order) {
    bool keep = true;
    for (const std::size_t m : front) {
      bool equal = true;
      for (std::size_t j = 0; j < trace.objectives && equal; ++j)
        equal = penalised(info, trace, m, j) == penalised(info, trace, r, j);
      if (equal || dominates(info, trace, m, r)) {
        keep = false;
        break;
      }
    }
    if (keep) front.push_back(r);
  }
  std::sort(front.begin(), front.end());
  return front;
}

std::size_t best_row(const ProblemInfo& info, const Trace& trace) {
  std::size_t best = npos;
  for (std::size_t r = 0; r < trace.size(); ++r)
    if (best == npos || better_row(info, trace, r, best)) best = r;
  return best;
}

std::vector<std::size_t> best_rows(const ProblemInfo& info, const Trace& trace, std::size_t k) {
  std::vector<std::size_t> rows;
  if (trace.objectives > 1) {
    std::vector<std::size_t> all(trace.size());
    std::iota(all.begin(), all.end(), std::size_t{0});
    rows = non_dominated(info, trace, all);
  } else {
    for (std::size_t r = 0; r < trace.size(); ++r)
      if (usable(trace, r)) rows.push_back(r);
    std::stable_sort(rows.begin(), rows.end(),
                     [&](std::size_t a, std::size_t b) { return better_row(info, trace, a, b); });
    // Distinct designs only: equal x rows (a grid listing a point twice) are seeded once.
    std::vector<std::size_t> distinct;
    for (const std::size_t r : rows) {
      bool seen = false;
      for (const std::size_t d : distinct)
        if (std::equal(trace.x_row(r).begin(), trace.x_row(r).end(), trace.x_row(d).begin())) seen = true;
      if (!seen) distinct.push_back(r);
      if (distinct.size() >= k) break;
    }
    rows = distinct;
  }
  if (rows.size() > k) rows.resize(k);
  return rows;
}

}  // namespace pkmx::opt
