#include "engine/evaluate.hpp"

#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "core/dynamics.hpp"
#include "core/evaluate.hpp"

namespace pkmx {

const char* to_string(DesignStatus status) {
  switch (status) {
    case DesignStatus::feasible: return "feasible";
    case DesignStatus::unreachable: return "unreachable";
    case DesignStatus::type1: return "type1";
    case DesignStatus::type2: return "type2";
    case DesignStatus::type2_crossed: return "type2_crossed";
    case DesignStatus::torque_limit: return "torque_limit";
  }
  return "unknown";
}

namespace {

// Reduces per-sample results to DesignMetrics; shared by both routes so they cannot drift apart.
class Accumulator {
 public:
  Accumulator(const StudyLimits& limits, WorkingMode mode) : limits_(limits) {
    m_.mode = mode.bits;
    first_.fill(-1);
    peak_motor_.fill(0.0);
    sum_sq_.fill(0.0);
  }

  void flag(DesignStatus s, std::int32_t sample) {
    std::int32_t& f = first_[static_cast<std::size_t>(s)];
    if (f < 0 || sample < f) f = sample;
  }
  /// A sample that cannot be evaluated: torque metrics become undefined.
  void fail(DesignStatus s, std::int32_t sample) {
    flag(s, sample);
    undefined_ = true;
  }
  void set_min_type1(double m) { m_.min_type1_margin = m; }
  void type1_sample(std::int32_t k, double margin) {
    m_.min_type1_margin = std::isnan(m_.min_type1_margin) ? margin : std::min(m_.min_type1_margin, margin);
    if (margin < limits_.min_type1_margin) flag(DesignStatus::type1, k);
  }

  void sample(std::int32_t k, const Vec3& tau, double type2_margin, double det_Jp) {
    min_type2_ = std::min(min_type2_, type2_margin);
    if (type2_margin < limits_.min_type2_margin) flag(DesignStatus::type2, k);
    const bool positive = det_Jp > 0.0;
    if (k > 0 && positive != last_positive_) flag(DesignStatus::type2_crossed, k);
    last_positive_ = positive;
    for (int i = 0; i < 3; ++i) {
      const double a = std::abs(tau(i));
      sum_sq_[static_cast<std::size_t>(i)] += tau(i) * tau(i);
      peak_motor_[static_cast<std::size_t>(i)] = std::max(peak_motor_[static_cast<std::size_t>(i)], a);
      if (a > peak_) {
        peak_ = a;
        m_.peak_sample = k;
        m_.peak_motor = static_cast<std::int8_t>(i);
      }
      if (a > limits_.max_torque) flag(DesignStatus::torque_limit, k);
    }
    ++count_;
  }

  DesignMetrics finish() {
    if (!undefined_ && count_ > 0) {
      m_.peak_torque = peak_;
      for (std::size_t i = 0; i < 3; ++i) {
        m_.peak_torque_motor[i] = peak_motor_[i];
        m_.rms_torque[i] = std::sqrt(sum_sq_[i] / static_cast<double>(count_));
      }
      m_.min_type2_margin = min_type2_;
    } else {
      m_.peak_sample = -1;
      m_.peak_motor = -1;
    }
    m_.status = DesignStatus::feasible;
    m_.fail_sample = -1;
    for (int s = 1; s < kDesignStatusCount; ++s) {
      if (first_[static_cast<std::size_t>(s)] >= 0) {
        m_.status = static_cast<DesignStatus>(s);
        m_.fail_sample = first_[static_cast<std::size_t>(s)];
        break;
      }
    }
    return m_;
  }

 private:
  const StudyLimits& limits_;
  DesignMetrics m_;
  std::array<std::int32_t, kDesignStatusCount> first_{};
  std::array<double, 3> peak_motor_{}, sum_sq_{};
  double peak_ = -1.0;
  double min_type2_ = 1.0;
  bool last_positive_ = false;
  bool undefined_ = false;
  std::int64_t count_ = 0;
};

template <class EvaluateMode>
DesignMetrics best_of_modes(const std::vector<WorkingMode>& modes, EvaluateMode&& evaluate) {
  DesignMetrics best;
  std::uint8_t feasible = 0;
  bool first = true;
  for (const WorkingMode mode : modes) {
    const DesignMetrics m = evaluate(mode);
    if (m.feasible()) ++feasible;
    if (first || better_candidate(m, best)) best = m;
    first = false;
  }
  best.feasible_modes = feasible;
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

DesignMetrics evaluate_mode_direct(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                                   const StudyLimits& limits, TorqueSeries* series) {
  Accumulator acc(limits, mode);
  if (series) *series = TorqueSeries{};
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const auto ks = static_cast<std::int32_t>(k);
    const PoseEvaluation ev = evaluate_pose(design, traj.p[k], traj.pdot[k], traj.pddot[k], mode);
    if (ev.status == PoseStatus::unreachable) {
      acc.fail(DesignStatus::unreachable, ks);
      break;
    }
    acc.type1_sample(ks, ev.jac.type1_margin);
    if (ev.status == PoseStatus::type1_singular) {
      acc.fail(DesignStatus::type1, ks);
      break;
    }
    if (ev.status == PoseStatus::type2_singular) {
      acc.fail(DesignStatus::type2, ks);
      break;
    }
    acc.sample(ks, ev.tau, ev.jac.type2_margin, ev.jac.det_Jp);
    if (series) {
      series->tau.push_back(ev.tau);
      series->type1_margin.push_back(ev.jac.type1_margin);
      series->type2_margin.push_back(ev.jac.type2_margin);
      series->det_Jp.push_back(ev.jac.det_Jp);
    }
  }
  return acc.finish();
}

DesignMetrics evaluate_design_direct(const Design& design, const SampledTrajectory& traj,
                                     const std::vector<WorkingMode>& modes, const StudyLimits& limits) {
  return best_of_modes(modes, [&](WorkingMode m) { return evaluate_mode_direct(design, traj, m, limits); });
}

LegTable build_leg_table(const Design& design, int leg_index, const SampledTrajectory& traj, int sign,
                         const StudyLimits& limits) {
  const Leg& leg = design.legs[static_cast<std::size_t>(leg_index)];
  const Vec2 base = leg.base();
  const double inv_length = 1.0 / design.characteristic_length;
  LegTable table;
  table.samples.resize(traj.size());
  for (std::size_t k = 0; k < traj.size(); ++k) {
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
    LegSample& out = table.samples[k];
    for (int c = 0; c < 3; ++c) {
      out.jp[c] = t.jp_row(c);
      out.force[c] = t.force(c);
    }
    out.j_theta = t.j_theta;
    out.row_norm = Vec3(t.jp_row.x(), t.jp_row.y(), t.jp_row.z() * inv_length).norm();
  }
  return table;
}

LegTables::LegTables(const Design& design, const std::array<Grid, 3>& offsets, const SampledTrajectory& traj,
                     const std::vector<WorkingMode>& modes, const StudyLimits& limits, bool parallel)
    : samples_(traj.size()), characteristic_length_(design.characteristic_length) {
  std::array<std::array<bool, 2>, 3> needed{};
  for (const WorkingMode m : modes)
    for (int i = 0; i < 3; ++i) needed[static_cast<std::size_t>(i)][m.sign(i) > 0 ? 1 : 0] = true;
  struct Task {
    int leg;
    std::uint32_t offset;
    int sign;
  };
  std::vector<Task> jobs;
  for (int i = 0; i < 3; ++i) {
    tables_[static_cast<std::size_t>(i)].resize(offsets[static_cast<std::size_t>(i)].size() * 2);
    for (std::uint32_t k = 0; k < offsets[static_cast<std::size_t>(i)].size(); ++k)
      for (int s = 0; s < 2; ++s)
        if (needed[static_cast<std::size_t>(i)][static_cast<std::size_t>(s)]) jobs.push_back({i, k, s ? +1 : -1});
  }
  auto build = [&](std::size_t j) {
    const Task& job = jobs[j];
    Design d = design;
    d.legs[static_cast<std::size_t>(job.leg)].offset = offsets[static_cast<std::size_t>(job.leg)][job.offset];
    tables_[static_cast<std::size_t>(job.leg)][job.offset * 2 + (job.sign > 0 ? 1 : 0)] =
        build_leg_table(d, job.leg, traj, job.sign, limits);
  };
  if (parallel) {
    oneapi::tbb::parallel_for(std::size_t{0}, jobs.size(), build);
  } else {
    for (std::size_t j = 0; j < jobs.size(); ++j) build(j);
  }
  platform_force_.resize(traj.size());
  for (std::size_t k = 0; k < traj.size(); ++k) platform_force_[k] = platform_task_force(design, traj.pddot[k]);
}

std::size_t LegTables::bytes() const {
  std::size_t n = platform_force_.size() * sizeof(Vec3);
  for (const auto& leg : tables_)
    for (const LegTable& t : leg) n += t.samples.size() * sizeof(LegSample);
  return n;
}

namespace {

// One mode of one design point being evaluated from leg tables, sample range by sample range.
struct ModeRun {
  Accumulator acc;
  const LegTable* t[3] = {nullptr, nullptr, nullptr};
  bool active = true;  // false once a sample cannot be evaluated (or the design never could)
  bool unreachable = false;

  ModeRun(const LegTables& tables, const std::array<std::uint32_t, 3>& offset_index, WorkingMode mode,
          const StudyLimits& limits)
      : acc(limits, mode) {
    double min_type1 = 1.0;
    for (int i = 0; i < 3; ++i) {
      t[i] = &tables.table(i, offset_index[static_cast<std::size_t>(i)], mode.sign(i));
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
    const Vec3* platform = tables.platform_force().data();
    const double inv_length = 1.0 / tables.characteristic_length();
    for (std::size_t k = k_begin; k < k_end; ++k) {
      const LegSample& a = t[0]->samples[k];
      const LegSample& b = t[1]->samples[k];
      const LegSample& c = t[2]->samples[k];
      const Vec3 r1(a.jp[0], a.jp[1], a.jp[2]);
      const double det = r1.dot(Vec3(b.jp[0], b.jp[1], b.jp[2]).cross(Vec3(c.jp[0], c.jp[1], c.jp[2])));
      const double type2 = std::min(1.0, std::abs(det) * inv_length / (a.row_norm * b.row_norm * c.row_norm));
      const auto ks = static_cast<std::int32_t>(k);
      if (type2 <= kSingularMargin) {
        acc.fail(DesignStatus::type2, ks);
        active = false;
        return;
      }
      Mat3 J_p;
      J_p << a.jp[0], a.jp[1], a.jp[2], b.jp[0], b.jp[1], b.jp[2], c.jp[0], c.jp[1], c.jp[2];
      const Vec3 J_theta(a.j_theta, b.j_theta, c.j_theta);
      // Same summation order as evaluate_pose: platform, then legs 1, 2, 3.
      Vec3 F = platform[k];
      F += Vec3(a.force[0], a.force[1], a.force[2]);
      F += Vec3(b.force[0], b.force[1], b.force[2]);
      F += Vec3(c.force[0], c.force[1], c.force[2]);
      Vec3 tau;
      torques_from_task_force(J_p, J_theta, F, tau);
      acc.sample(ks, tau, type2, det);
    }
  }

  DesignMetrics finish() {
    DesignMetrics m = acc.finish();
    // A leg out of reach somewhere: its margins over the samples it reached say nothing useful.
    if (unreachable) m.min_type1_margin = DesignMetrics::nan();
    return m;
  }
};

// Design points per tile and samples per chunk: a tile's tables for one chunk (at most
// 3 x kTile x kChunk x 64 bytes) stay in cache while every design of the tile consumes them.
constexpr std::size_t kTile = 32;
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

void evaluate_designs_separated(const LegTables& tables, std::span<const std::array<std::uint32_t, 3>> offset_index,
                                const std::vector<WorkingMode>& modes, const StudyLimits& limits,
                                std::span<DesignMetrics> out) {
  const std::size_t samples = tables.samples();
  std::array<std::optional<ModeRun>, kTile> runs;
  std::array<std::uint8_t, kTile> feasible{};
  for (std::size_t tile = 0; tile < offset_index.size(); tile += kTile) {
    const std::size_t n = std::min(kTile, offset_index.size() - tile);
    feasible.fill(0);
    for (std::size_t m = 0; m < modes.size(); ++m) {
      for (std::size_t d = 0; d < n; ++d) runs[d].emplace(tables, offset_index[tile + d], modes[m], limits);
      for (std::size_t k = 0; k < samples; k += kChunk) {
        const std::size_t k_end = std::min(samples, k + kChunk);
        for (std::size_t d = 0; d < n; ++d) runs[d]->advance(tables, k, k_end);
      }
      // The same choice as best_of_modes: candidates in mode order, ties keep the earlier.
      for (std::size_t d = 0; d < n; ++d) {
        const DesignMetrics x = runs[d]->finish();
        if (x.feasible()) ++feasible[d];
        if (m == 0 || better_candidate(x, out[tile + d])) out[tile + d] = x;
      }
    }
    for (std::size_t d = 0; d < n; ++d) out[tile + d].feasible_modes = feasible[d];
  }
}

}  // namespace pkmx
