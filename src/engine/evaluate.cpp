#include "engine/evaluate.hpp"

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <optional>
#include <type_traits>

#include <sys/mman.h>

#include "core/dynamics.hpp"
#include "core/evaluate.hpp"
#include "engine/accumulator.hpp"
#include "engine/evaluate_kernel.hpp"

namespace pkmx {

const char* to_string(DesignStatus status) {
  switch (status) {
    case DesignStatus::feasible: return "feasible";
    case DesignStatus::unreachable: return "unreachable";
    case DesignStatus::type1: return "type1";
    case DesignStatus::type2: return "type2";
    case DesignStatus::type2_crossed: return "type2_crossed";
    case DesignStatus::torque_limit: return "torque_limit";
    case DesignStatus::interference: return "interference";
    case DesignStatus::elbow_range: return "elbow_range";
    case DesignStatus::platform_joint_range: return "platform_joint_range";
    case DesignStatus::motor_speed: return "motor_speed";
    case DesignStatus::motor_acceleration: return "motor_acceleration";
    case DesignStatus::position_error: return "position_error";
    case DesignStatus::orientation_error: return "orientation_error";
    case DesignStatus::dexterity: return "dexterity";
    case DesignStatus::footprint: return "footprint";
  }
  return "unknown";
}

namespace {

/// evaluate(mode) or evaluate(mode, some_feasible): whether an earlier mode was feasible.
template <class EvaluateMode>
DesignMetrics best_of_modes(const std::vector<WorkingMode>& modes, EvaluateMode&& evaluate) {
  DesignMetrics best;
  std::uint8_t feasible = 0, mask = 0;
  bool first = true;
  for (const WorkingMode mode : modes) {
    DesignMetrics m;
    if constexpr (std::is_invocable_v<EvaluateMode&, WorkingMode, bool>) m = evaluate(mode, feasible > 0);
    else m = evaluate(mode);
    if (m.feasible()) {
      ++feasible;
      mask = static_cast<std::uint8_t>(mask | (1U << mode.bits));
    }
    if (first || better_candidate(m, best)) best = m;
    first = false;
  }
  best.feasible_modes = feasible;
  best.feasible_mask = mask;
  return best;
}

}  // namespace

bool better_candidate(const DesignMetrics& a, const DesignMetrics& b) {
  if (a.feasible() != b.feasible()) return a.feasible();
  if (!a.feasible() && a.status != b.status) return a.status > b.status;
  const bool a_nan = std::isnan(a.peak_torque), b_nan = std::isnan(b.peak_torque);
  if (a_nan || b_nan) return !a_nan && b_nan;
  return a.peak_torque < b.peak_torque;
}

namespace {

// evaluate_mode_direct; with stop_if_infeasible it returns at the first sample where some
// condition of infeasibility holds (the status is then infeasible, the other metrics partial).
// The samples go through the kernel in batches (PoseEvaluator::evaluate_briefs), growing from 8
// so that a mode that fails at once costs little; the accumulator sees them in order.
DesignMetrics mode_direct(const PoseEvaluator& evaluator, const SampledTrajectory& traj, const OrientationTrig& trig,
                          WorkingMode mode, const StudyLimits& limits, TorqueSeries* series, bool stop_if_infeasible) {
  MetricsAccumulator acc(limits, mode);
  if (series) *series = TorqueSeries{};
  std::array<PoseBrief, PoseEvaluator::kMaxBatch> briefs;
  std::size_t batch = 8;
  for (std::size_t first = 0; first < traj.size(); first += batch, batch = std::min(2 * batch, briefs.size())) {
    const std::size_t count = std::min(batch, traj.size() - first);
    evaluator.evaluate_briefs(&traj.p[first], &traj.pdot[first], &traj.pddot[first], count, mode, briefs.data(),
                              &trig.cos_phi[first], &trig.sin_phi[first]);
    for (std::size_t j = 0; j < count; ++j) {
      const PoseBrief& ev = briefs[j];
      const auto ks = static_cast<std::int32_t>(first + j);
      if (ev.status == PoseStatus::unreachable) {
        acc.fail(DesignStatus::unreachable, ks);
        return acc.finish();
      }
      acc.type1_sample(ks, ev.type1_margin);
      if (ev.status == PoseStatus::type1_singular) {
        acc.fail(DesignStatus::type1, ks);
        return acc.finish();
      }
      if (ev.status == PoseStatus::type2_singular) {
        acc.fail(DesignStatus::type2, ks);
        return acc.finish();
      }
      acc.sample(ks, ev.tau, ev.type2_margin, ev.det_Jp);
      if (series) {
        series->tau.push_back(ev.tau);
        series->type1_margin.push_back(ev.type1_margin);
        series->type2_margin.push_back(ev.type2_margin);
        series->det_Jp.push_back(ev.det_Jp);
      }
      if (stop_if_infeasible && acc.flagged()) return acc.finish();
    }
  }
  return acc.finish();
}

}  // namespace

DesignMetrics evaluate_mode_direct(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                                   const StudyLimits& limits, TorqueSeries* series) {
  return mode_direct(PoseEvaluator(design), traj, OrientationTrig(traj), mode, limits, series, false);
}

DesignMetrics evaluate_design_direct(const Design& design, const SampledTrajectory& traj,
                                     const std::vector<WorkingMode>& modes, const StudyLimits& limits) {
  // Once some mode is feasible a later mode stops at its first infeasible sample: it cannot be
  // kept, and it is not feasible, so nothing stored changes.
  const PoseEvaluator evaluator(design);
  const OrientationTrig trig(traj);
  return best_of_modes(modes, [&](WorkingMode mode, bool some_feasible) {
    return mode_direct(evaluator, traj, trig, mode, limits, nullptr, some_feasible);
  });
}

DesignMetrics evaluate_design_direct_full(const Design& design, const SampledTrajectory& traj,
                                          const std::vector<WorkingMode>& modes, const StudyLimits& limits) {
  return best_of_modes(modes, [&](WorkingMode m) { return evaluate_mode_direct(design, traj, m, limits); });
}

namespace {

// One leg's table: its summary, and field c of sample k written at out[(k * kLegFields + c) * stride]
// (stride 1: the LegSample array; LegTables' row stride: its structure of arrays). Samples from
// the first unreachable or singular one on are zero.
LegSummary build_leg_samples(const Design& design, int leg_index, const SampledTrajectory& traj, int sign,
                             const StudyLimits& limits, double* out, std::size_t stride) {
  const Leg& leg = design.legs[static_cast<std::size_t>(leg_index)];
  const Vec2 base = leg.base();
  const double inv_length = 1.0 / design.characteristic_length;
  LegSummary table;
  std::size_t k = 0;
  for (; k < traj.size(); ++k) {
    const Pose& p = traj.p[k];
    const auto ks = static_cast<std::int32_t>(k);
    // Exactly the arithmetic of inverse_kinematics, so both routes agree to the last bit.
    const LegSolution s = solve_leg(leg, base, platform_joint_world(leg, p), sign);
    const Vec2 arm = platform_arm(s, p);
    if (!s.reachable) {
      table.first_unreachable = ks;
      break;
    }
    const double margin = std::abs(s.sin_gap);
    table.min_type1_margin = std::min(table.min_type1_margin, margin);
    if (margin < limits.min_type1_margin && table.first_below_type1 < 0) table.first_below_type1 = ks;
    if (margin <= kSingularMargin) {
      table.first_singular = ks;
      break;
    }
    Vec2 v_B, a_B;
    platform_joint_motion(arm, traj.pdot[k], traj.pddot[k], v_B, a_B);
    const LegTaskTerms t = leg_task_terms(leg, s, arm, leg_rates(leg, s, v_B, a_B), design.gravity);
    LegSample x;
    for (int c = 0; c < 3; ++c) {
      x.jp[c] = t.jp_row(c);
      x.force[c] = t.force(c);
    }
    x.j_theta = t.j_theta;
    x.row_norm = Vec3(t.jp_row.x(), t.jp_row.y(), t.jp_row.z() * inv_length).norm();
    const double* f = reinterpret_cast<const double*>(&x);
    for (std::size_t c = 0; c < kLegFields; ++c) out[(k * kLegFields + c) * stride] = f[c];
  }
  for (; k < traj.size(); ++k)
    for (std::size_t c = 0; c < kLegFields; ++c) out[(k * kLegFields + c) * stride] = 0.0;
  return table;
}

}  // namespace

LegTable build_leg_table(const Design& design, int leg_index, const SampledTrajectory& traj, int sign,
                         const StudyLimits& limits) {
  LegTable table;
  table.samples.resize(traj.size());  // every sample written by build_leg_samples
  static_cast<LegSummary&>(table) = build_leg_samples(design, leg_index, traj, sign, limits,
                                                      reinterpret_cast<double*>(table.samples.data()), 1);
  return table;
}

void LegTables::FreeAligned::operator()(double* p) const { std::free(p); }

namespace {

// 64-byte aligned; a block of several MB (a large grid's tables) on transparent huge pages where
// the system offers them on request: a fresh table is first touched as a few 2 MB pages instead
// of a thousand 4 kB ones (page faults are expensive, in virtual machines even more).
double* allocate_lanes(std::size_t bytes) {
  constexpr std::size_t kHuge = std::size_t{2} << 20;
  const bool huge = bytes >= 2 * kHuge;
  const std::size_t align = huge ? kHuge : 64;
  const std::size_t size = std::max<std::size_t>(align, (bytes + align - 1) / align * align);
  void* p = std::aligned_alloc(align, size);
  if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  if (huge) (void)madvise(p, size, MADV_HUGEPAGE);  // a hint: without it, 4 kB pages
#endif
  return static_cast<double*>(p);
}

}  // namespace

LegTables::LegTables(const Design& design, const std::array<Grid, 3>& offsets, const SampledTrajectory& traj,
                     const std::vector<WorkingMode>& modes, const StudyLimits& limits, bool parallel)
    : samples_(traj.size()), characteristic_length_(design.characteristic_length) {
  std::array<std::array<bool, 2>, 3> needed{};
  for (const WorkingMode m : modes)
    for (int i = 0; i < 3; ++i) needed[static_cast<std::size_t>(i)][sign_index(m.sign(i))] = true;
  // A task builds up to 8 consecutive offsets of a leg: the 8 doubles of a cache line of each row,
  // so that tasks run in parallel never write the same line.
  struct Task {
    int leg;
    std::uint32_t offset, count;
    int sign;
  };
  std::vector<Task> jobs;
  for (std::size_t i = 0; i < 3; ++i) {
    const std::size_t n = offsets[i].size();
    summaries_[i].resize(n * 2);
    count_[i] = n;
    // Rows of whole cache lines (stride a multiple of 8 doubles), extended cyclically by at
    // least kMaxVectorLanes - 1 entries (filled after the build).
    stride_[i] = (n + kernel::kMaxVectorLanes - 1 + 7) / 8 * 8;
    for (std::size_t s = 0; s < 2; ++s) {
      if (!needed[i][s]) continue;
      for (std::uint32_t k = 0; k < n; k += 8)
        jobs.push_back({static_cast<int>(i), k, std::min<std::uint32_t>(8, static_cast<std::uint32_t>(n) - k), s ? +1 : -1});
    }
  }
  // One block for all of them, every entry written by the build (no zero-fill).
  std::size_t doubles = 0;
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t s = 0; s < 2; ++s)
      if (needed[i][s]) doubles += samples_ * kLegFields * stride_[i];
  block_.reset(allocate_lanes(doubles * sizeof(double)));
  doubles = 0;
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t s = 0; s < 2; ++s)
      if (needed[i][s]) {
        lanes_[i][s] = block_.get() + doubles;
        doubles += samples_ * kLegFields * stride_[i];
      }
  auto build = [&](std::size_t j) {
    const Task& job = jobs[j];
    const auto leg = static_cast<std::size_t>(job.leg);
    Design d = design;
    for (std::uint32_t o = job.offset; o < job.offset + job.count; ++o) {
      d.legs[leg].offset = offsets[leg][o];
      summaries_[leg][o * 2 + sign_index(job.sign)] = build_leg_samples(
          d, job.leg, traj, job.sign, limits, lanes_[leg][sign_index(job.sign)] + o, stride_[leg]);
    }
  };
  if (parallel) {
    oneapi::tbb::parallel_for(std::size_t{0}, jobs.size(), build);
  } else {
    for (std::size_t j = 0; j < jobs.size(); ++j) build(j);
  }
  for (std::size_t i = 0; i < 3; ++i)
    for (double* l : lanes_[i]) {
      if (!l || count_[i] == 0) continue;
      for (std::size_t row = 0; row < samples_ * kLegFields; ++row) {
        double* r = l + row * stride_[i];
        // r[q] = r[q mod n], filled in increasing q from r[q - n], already final.
        for (std::size_t q = count_[i]; q < stride_[i]; ++q) r[q] = r[q - count_[i]];
      }
    }
  platform_force_.resize(traj.size());
  for (std::size_t k = 0; k < traj.size(); ++k) platform_force_[k] = platform_task_force(design, traj.pddot[k]);
}

std::size_t LegTables::bytes() const {
  std::size_t n = platform_force_.size() * sizeof(Vec3);
  for (std::size_t i = 0; i < 3; ++i)
    for (const double* l : lanes_[i])
      if (l) n += samples_ * kLegFields * stride_[i] * sizeof(double);
  return n;
}

namespace {

// One mode of one design point being evaluated from leg tables, sample range by sample range.
struct ModeRun {
  MetricsAccumulator acc;
  const LegSummary* t[3] = {nullptr, nullptr, nullptr};
  std::array<std::uint32_t, 3> offset{};
  WorkingMode mode;
  bool active = true;  // false once a sample cannot be evaluated (or the design never could)
  bool unreachable = false;
  bool pruned = false;    // bounded evaluation: can no longer be the design's kept mode
  std::size_t next = 0;   // first sample not yet evaluated

  ModeRun(const LegTables& tables, const std::array<std::uint32_t, 3>& offset_index, WorkingMode run_mode,
          const StudyLimits& limits)
      : acc(limits, run_mode), offset(offset_index), mode(run_mode) {
    double min_type1 = 1.0;
    for (int i = 0; i < 3; ++i) {
      t[i] = &tables.summary(i, offset_index[static_cast<std::size_t>(i)], mode.sign(i));
      min_type1 = std::min(min_type1, t[i]->min_type1_margin);
      if (t[i]->first_unreachable >= 0) {
        acc.fail(DesignStatus::unreachable, t[i]->first_unreachable);
        active = false;
        unreachable = true;
      }
      if (t[i]->first_below_type1 >= 0) acc.flag(DesignStatus::type1, t[i]->first_below_type1);
      if (t[i]->first_singular >= 0) {
        acc.fail(DesignStatus::type1, t[i]->first_singular);
        active = false;
      }
    }
    acc.set_min_type1(min_type1);
  }

  void advance(const LegTables& tables, std::size_t k_begin, std::size_t k_end) {
    if (!active) return;
    for (std::size_t k = k_begin; k < k_end; ++k)
      if (!full_sample(tables, k)) return;
    next = k_end;
  }

  /// One sample, every metric. False when the sample cannot be evaluated (the run ends).
  bool full_sample(const LegTables& tables, std::size_t k) {
    const LegSample a = sample(tables, 0, k), b = sample(tables, 1, k), c = sample(tables, 2, k);
    const Vec3 r1(a.jp[0], a.jp[1], a.jp[2]);
    const double det = r1.dot(Vec3(b.jp[0], b.jp[1], b.jp[2]).cross(Vec3(c.jp[0], c.jp[1], c.jp[2])));
    const double type2 =
        std::min(1.0, std::abs(det) * (1.0 / tables.characteristic_length()) / (a.row_norm * b.row_norm * c.row_norm));
    const auto ks = static_cast<std::int32_t>(k);
    if (type2 <= kSingularMargin) {
      acc.fail(DesignStatus::type2, ks);
      active = false;
      return false;
    }
    Mat3 J_p;
    J_p << a.jp[0], a.jp[1], a.jp[2], b.jp[0], b.jp[1], b.jp[2], c.jp[0], c.jp[1], c.jp[2];
    const Vec3 J_theta(a.j_theta, b.j_theta, c.j_theta);
    // Same summation order as evaluate_pose: platform, then legs 1, 2, 3.
    Vec3 F = tables.platform_force()[k];
    F += Vec3(a.force[0], a.force[1], a.force[2]);
    F += Vec3(b.force[0], b.force[1], b.force[2]);
    F += Vec3(c.force[0], c.force[1], c.force[2]);
    Vec3 tau;
    torques_from_task_force(J_p, J_theta, F, tau);
    acc.sample(ks, tau, type2, det);
    return true;
  }

  LegSample sample(const LegTables& tables, int leg, std::size_t k) const {
    LegSample x;
    auto* f = reinterpret_cast<double*>(&x);
    for (std::size_t c = 0; c < kLegFields; ++c)
      f[c] = tables.field(leg, offset[static_cast<std::size_t>(leg)], mode.sign(leg), k, c);
    return x;
  }

  /// Finishes an unpruned run stopped by the bounded kernel: every metric, as an uninterrupted run.
  void resume(const LegTables& tables) { advance(tables, next, tables.samples()); }

  /// Reached the last sample with no condition of infeasibility.
  bool feasible(std::size_t samples) const { return active && next == samples && !acc.flagged(); }

  DesignMetrics finish() {
    DesignMetrics m = acc.finish();
    // A leg out of reach somewhere: its margins over the samples it reached say nothing useful.
    if (unreachable) m.min_type1_margin = DesignMetrics::nan();
    return m;
  }
};

// Design points per tile and samples per chunk: the tables a tile reads for one chunk stay in
// cache while every design of the tile consumes them, and the terms that legs 1 and 2 alone
// give are computed once per tile, chunk and pair of their offsets (evaluate_kernel.cpp): tiles
// of several rows of leg 3's offsets amortise that (tiles of 128 designs rather than 32: the
// kernel's benchmark about 25 % faster; 16 to 128 samples per chunk made no difference).
constexpr std::size_t kTile = 128;
constexpr std::size_t kChunk = 128;

}  // namespace

DesignMetrics evaluate_mode_separated(const LegTables& tables, const std::array<std::uint32_t, 3>& offset_index,
                                      WorkingMode mode, const StudyLimits& limits) {
  ModeRun run(tables, offset_index, mode, limits);
  run.advance(tables, 0, tables.samples());
  return run.finish();
}

DesignMetrics evaluate_design_separated(const LegTables& tables, const std::array<std::uint32_t, 3>& offset_index,
                                        const std::vector<WorkingMode>& modes, const StudyLimits& limits) {
  return best_of_modes(modes,
                       [&](WorkingMode m) { return evaluate_mode_separated(tables, offset_index, m, limits); });
}

namespace {

static_assert(kTile == kernel::kTileLanes);

// Lane d of the kernel state for a fresh run (the MetricsAccumulator's initial state).
void start_lane(kernel::TileInput& in, kernel::TileState& st, std::size_t d, const ModeRun& run, bool live,
                double bound) {
  for (std::size_t i = 0; i < 3; ++i) in.index[i][d] = run.offset[i];
  for (int i = 0; i < 3; ++i) st.sum_sq[i][d] = st.peak_motor[i][d] = 0.0;
  st.peak[d] = st.peak_sample[d] = st.peak_motor_index[d] = -1.0;
  st.min_type2[d] = 1.0;
  st.first_type2[d] = st.first_crossed[d] = st.first_torque[d] = st.failed[d] = kernel::kNone;
  st.last_positive[d] = 0.0;
  st.active[d] = live ? 1.0 : 0.0;
  st.bound[d] = bound;
  st.pruned[d] = 0.0;
  st.next[d] = static_cast<double>(run.next);
}

// The legs' tables of one mode (every lane of a tile runs the same mode).
void set_mode(kernel::TileInput& in, const LegTables& tables, WorkingMode mode) {
  for (int i = 0; i < 3; ++i) in.legs[i] = tables.lanes(i, mode.sign(i));
}

kernel::TileInput tile_input(const LegTables& tables, const StudyLimits& limits) {
  kernel::TileInput in;
  for (int i = 0; i < 3; ++i) {
    in.stride[i] = tables.stride(i);
    in.count[i] = tables.offsets(i);
  }
  in.platform_force = tables.platform_force().data();
  in.inv_length = 1.0 / tables.characteristic_length();
  in.min_type2_margin = limits.min_type2_margin;
  in.max_torque = limits.max_torque;
  in.singular_margin = kSingularMargin;
  return in;
}

// Every mode of every design, in full (the reference for the bounded evaluation): one mode of a
// tile at a time through the SIMD kernel, lanes across the tile's designs.
void evaluate_designs_full(const LegTables& tables, std::span<const std::array<std::uint32_t, 3>> offset_index,
                           const std::vector<WorkingMode>& modes, const StudyLimits& limits,
                           std::span<DesignMetrics> out) {
  const std::size_t samples = tables.samples();
  std::array<std::optional<ModeRun>, kTile> runs;
  std::array<std::uint8_t, kTile> feasible{}, mask{};
  kernel::TileInput in = tile_input(tables, limits);
  kernel::TileState st;
  for (std::size_t tile = 0; tile < offset_index.size(); tile += kTile) {
    const std::size_t n = std::min(kTile, offset_index.size() - tile);
    feasible.fill(0);
    mask.fill(0);
    for (std::size_t m = 0; m < modes.size(); ++m) {
      set_mode(in, tables, modes[m]);
      // Lanes past n copy the last design's offsets (so they load what its lane loads) and stay inactive.
      for (std::size_t d = 0; d < kTile; ++d) {
        if (d < n) runs[d].emplace(tables, offset_index[tile + d], modes[m], limits);
        const ModeRun& run = *runs[std::min(d, n - 1)];
        start_lane(in, st, d, run, d < n && run.active, std::numeric_limits<double>::infinity());
      }
      for (std::size_t k = 0; k < samples; k += kChunk) kernel::advance_tile(in, st, n, k, std::min(samples, k + kChunk));
      // The same choice as best_of_modes: candidates in mode order, ties keep the earlier.
      for (std::size_t d = 0; d < n; ++d) {
        ModeRun& run = *runs[d];
        if (run.active) run.acc.absorb(st, d, 0);
        const DesignMetrics x = run.finish();
        if (x.feasible()) {
          ++feasible[d];
          mask[d] = static_cast<std::uint8_t>(mask[d] | (1U << modes[m].bits));
        }
        if (m == 0 || better_candidate(x, out[tile + d])) out[tile + d] = x;
      }
    }
    for (std::size_t d = 0; d < n; ++d) {
      out[tile + d].feasible_modes = feasible[d];
      out[tile + d].feasible_mask = mask[d];
    }
  }
}

constexpr std::size_t kMaxModes = 8;

// Bounded: a mode stops as soon as it cannot be the kept one. Through the kernel's bounded form:
//  - at the first sample where some condition of infeasibility holds the run stops (next points
//    past that sample, so resume() can finish it if every mode turns out infeasible);
//  - once its running peak exceeds the bound (the best feasible peak of the design's modes
//    evaluated before it) it can no longer be chosen: it is pruned, and is followed only until
//    it turns infeasible or ends, so feasible_modes stays exact (its torques are still computed:
//    they decide the torque limit where one applies).
// The modes of a design run one after the other (the previous design's kept mode first, as
// neighbouring designs mostly keep the same mode, so the bound is tight early); the kept mode
// and its metrics are chosen exactly as best_of_modes does, in mode order.
void evaluate_designs_bounded(const LegTables& tables, std::span<const std::array<std::uint32_t, 3>> offset_index,
                              const std::vector<WorkingMode>& modes, const StudyLimits& limits,
                              std::span<DesignMetrics> out) {
  kernel::TileInput in = tile_input(tables, limits);
  kernel::TileState st;
  const std::size_t samples = tables.samples();
  const std::size_t n_modes = modes.size();
  std::array<std::array<std::optional<ModeRun>, kMaxModes>, kTile> runs;
  std::array<std::uint8_t, kMaxModes> order{};
  std::array<double, kTile> bound{};
  std::array<std::uint8_t, kTile> feasible{}, mask{};
  std::size_t hint = 0;
  for (std::size_t tile = 0; tile < offset_index.size(); tile += kTile) {
    const std::size_t n = std::min(kTile, offset_index.size() - tile);
    for (std::size_t d = 0; d < n; ++d) {
      feasible[d] = 0;
      mask[d] = 0;
      bound[d] = std::numeric_limits<double>::infinity();
    }
    // Order of evaluation only, not of choice: the hint first, then the others in mode order;
    // the same for every design of the tile, so the kernel's lanes run one mode.
    std::size_t slot = 0;
    order[slot++] = static_cast<std::uint8_t>(hint);
    for (std::size_t m = 0; m < n_modes; ++m)
      if (m != hint) order[slot++] = static_cast<std::uint8_t>(m);
    for (std::size_t r = 0; r < n_modes; ++r) {
      const std::size_t m = order[r];
      set_mode(in, tables, modes[m]);
      for (std::size_t d = 0; d < n; ++d) runs[d][m].emplace(tables, offset_index[tile + d], modes[m], limits);
      // Lanes past n copy the last design's offsets and stay inactive.
      for (std::size_t d = 0; d < kTile; ++d) {
        const std::size_t e = std::min(d, n - 1);
        const ModeRun& run = *runs[e][m];
        start_lane(in, st, d, run, d < n && run.active && !run.acc.flagged(), bound[e]);
      }
      for (std::size_t k = 0; k < samples; k += kChunk) {
        kernel::advance_tile(in, st, n, k, std::min(samples, k + kChunk), true);
      }
      for (std::size_t d = 0; d < n; ++d) {
        ModeRun& run = *runs[d][m];
        if (!run.active || run.acc.flagged()) continue;  // never started
        run.acc.absorb(st, d, run.next);
        run.pruned = st.pruned[d] > 0.0;
        run.next = static_cast<std::size_t>(st.next[d]);
        if (st.failed[d] < kernel::kNone) run.active = false;
      }
      for (std::size_t d = 0; d < n; ++d) {
        const ModeRun& run = *runs[d][m];
        if (!run.feasible(samples)) continue;
        ++feasible[d];
        mask[d] = static_cast<std::uint8_t>(mask[d] | (1U << modes[m].bits));
        if (!run.pruned) bound[d] = std::min(bound[d], run.acc.peak());
      }
    }
    for (std::size_t d = 0; d < n; ++d) {
      // Some mode feasible: the kept one is among the feasible unpruned runs (all complete).
      // None: every run is finished in full and the least bad kept, as best_of_modes does.
      const bool any = feasible[d] > 0;
      bool first = true;
      std::size_t kept = 0;
      DesignMetrics& o = out[tile + d];
      for (std::size_t m = 0; m < n_modes; ++m) {
        ModeRun& run = *runs[d][m];
        if (any && (run.pruned || !run.feasible(samples))) continue;
        if (!any) run.resume(tables);
        const DesignMetrics x = run.finish();
        if (first || better_candidate(x, o)) {
          o = x;
          kept = m;
        }
        first = false;
      }
      o.feasible_modes = feasible[d];
      o.feasible_mask = mask[d];
      hint = kept;
    }
  }
}

}  // namespace

void evaluate_designs_separated(const LegTables& tables, std::span<const std::array<std::uint32_t, 3>> offset_index,
                                const std::vector<WorkingMode>& modes, const StudyLimits& limits,
                                std::span<DesignMetrics> out, bool bound_modes) {
  if (!(limits.max_torque >= 0.0) && !std::isnan(limits.max_torque)) {
    // Outside the kernel's contract (it flags the torque limit from the running peak, which
    // starts at -1): the scalar route, one design at a time. Job files cannot ask for this.
    for (std::size_t i = 0; i < offset_index.size(); ++i)
      out[i] = evaluate_design_separated(tables, offset_index[i], modes, limits);
    return;
  }
  if (bound_modes && modes.size() > 1 && modes.size() <= kMaxModes) {
    evaluate_designs_bounded(tables, offset_index, modes, limits, out);
  } else {
    evaluate_designs_full(tables, offset_index, modes, limits, out);
  }
}

}  // namespace pkmx
