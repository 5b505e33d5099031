#include "engine/online.hpp"

#include <algorithm>
#include <cmath>

#include "core/evaluate.hpp"
#include "core/pose_kernel.hpp"
#include "engine/accumulator.hpp"
#include "engine/online_kernel.hpp"

namespace pkmx {

const char* to_string(AxisStatus status) {
  switch (status) {
    case AxisStatus::ok: return "ok";
    case AxisStatus::stroke: return "axis_stroke";
    case AxisStatus::speed: return "axis_speed";
    case AxisStatus::acceleration: return "axis_acceleration";
    case AxisStatus::force: return "axis_force";
  }
  return "unknown";
}

double trapezoid_weight(std::span<const double> t, std::size_t k) {
  const std::size_t n = t.size();
  if (n < 2) return 0.0;
  if (k == 0) return (t[1] - t[0]) / 2.0;
  if (k + 1 == n) return (t[n - 1] - t[n - 2]) / 2.0;
  return (t[k + 1] - t[k - 1]) / 2.0;
}

namespace {

using AxisStates = std::array<AxisState, 3>;

/// Samples per call of OnlineReducer::axes (the kernel's block).
inline constexpr std::size_t kAxisBlockMax = pose_kernel::kBlock;

/// What the reduction reads of one sample's pose evaluation (PoseEvaluation's fields): the
/// margins and det J_p unless unreachable, tau, F and thetadot when ok, theta when ok and a
/// series is kept (the vectors are left unset otherwise: nothing reads them).
struct SampleResult {
  PoseStatus status = PoseStatus::unreachable;
  double type1_margin = 0.0, type2_margin = 0.0, det_Jp = 0.0;
  Vec3 tau, force, theta_dot, theta;
};

SampleResult result_of(const PoseEvaluation& ev) {
  SampleResult r;
  r.status = ev.status;
  r.type1_margin = ev.jac.type1_margin;
  r.type2_margin = ev.jac.type2_margin;
  r.det_Jp = ev.jac.det_Jp;
  if (ev.ok()) {
    r.tau = ev.tau;
    r.force = ev.force;
    r.theta_dot = ev.rates.theta_dot;
    r.theta = ev.ik.theta();
  }
  return r;
}

/// The axes' states at sample k: from the paths, or the design's offset at rest.
AxisStates axis_states(const Design& design, const AxisPaths& paths, std::size_t k) {
  AxisStates a;
  for (std::size_t i = 0; i < 3; ++i) {
    if (paths.values[i].empty()) {
      a[i] = AxisState{design.legs[i].offset, 0.0, 0.0};
    } else {
      a[i] = paths.table->at(k, paths.values[i]);
    }
  }
  return a;
}

/// The reduction of both routes, sample by sample in order: the offline reduction
/// (MetricsAccumulator) for the design metrics, plus the axes, the forces and the energy.
class OnlineReducer {
 public:
  OnlineReducer(const Design& design, const SampledTrajectory& traj, WorkingMode mode, const AxisPaths& paths,
                const StudyLimits& limits, const AxisLimits& axis_limits, OnlineSeries* series)
      : design_(design), traj_(traj), paths_(paths), axis_limits_(axis_limits), series_(series), acc_(limits, mode) {
    for (std::size_t i = 0; i < 3; ++i) {
      moving_[i] = !paths.values[i].empty();
      if (moving_[i]) moving_axes_[moving_count_++] = i;
      half_stroke_[i] = 0.5 * design.legs[i].stroke;
      bounds_.half_stroke[i] = half_stroke_[i];
    }
    pose_limits_ = {limits.min_type1_margin, limits.min_type2_margin, limits.max_torque, axis_limits.max_force};
    bounds_.max_speed = axis_limits.max_speed;
    bounds_.max_acceleration = axis_limits.max_acceleration;
    first_axis_.fill(-1);
    if (series_) *series_ = OnlineSeries{};
  }

  /// The axes of samples k0 .. k0 + n - 1 (s, sdot, sddot of axis i at sample k0 + j in
  /// s[i][j], ...): every sample walked, its pose evaluated or not. Maxima and first samples only,
  /// so a block at a time gives what sample by sample does.
  void axes(std::int32_t k0, std::size_t n, const double (*s)[kAxisBlockMax], const double (*s_dot)[kAxisBlockMax],
            const double (*s_ddot)[kAxisBlockMax]) {
    if (moving_count_ == 0) return;
    // One loop for every axis, a running maximum per axis (their chains side by side), then the
    // largest of them; the axes at rest are not read.
    double excess_max[3], speed_max[3], accel_max[3];
    for (std::size_t i = 0; i < 3; ++i) {
      excess_max[i] = out_.stroke_excess, speed_max[i] = out_.peak_axis_speed, accel_max[i] = out_.peak_axis_acceleration;
    }
    for (std::size_t j = 0; j < n; ++j) {
      const auto k = k0 + static_cast<std::int32_t>(j);
      for (std::size_t i = 0; i < 3; ++i) {
        if (!moving_[i]) continue;
        const double excess = std::abs(s[i][j]) - half_stroke_[i];
        if (excess > excess_max[i]) excess_max[i] = excess;
        if (excess > 1e-12) flag(AxisStatus::stroke, k);
        const double speed = std::abs(s_dot[i][j]), accel = std::abs(s_ddot[i][j]);
        speed_max[i] = std::max(speed_max[i], speed);
        accel_max[i] = std::max(accel_max[i], accel);
        if (speed > axis_limits_.max_speed) flag(AxisStatus::speed, k);
        if (accel > axis_limits_.max_acceleration) flag(AxisStatus::acceleration, k);
      }
    }
    for (std::size_t i = 0; i < 3; ++i) {
      if (excess_max[i] > out_.stroke_excess) out_.stroke_excess = excess_max[i];
      out_.peak_axis_speed = std::max(out_.peak_axis_speed, speed_max[i]);
      out_.peak_axis_acceleration = std::max(out_.peak_axis_acceleration, accel_max[i]);
    }
  }

  /// axes() for samples k0 .. k0 + n - 1 of a kernel block, the maxima and first samples in
  /// lanes (online_kernel::reduce_axes): the same state.
  void axes(std::int32_t k0, std::size_t n, const pose_kernel::AxisBlock& ax) {
    if (moving_count_ == 0 || n == 0) return;
    online_kernel::AxesReduction r;
    online_kernel::reduce_axes(ax, moving_, n, bounds_, r);
    for (std::size_t i = 0; i < 3; ++i) {
      if (!moving_[i]) continue;
      if (r.excess_max[i] > out_.stroke_excess) out_.stroke_excess = r.excess_max[i];
      out_.peak_axis_speed = std::max(out_.peak_axis_speed, r.speed_max[i]);
      out_.peak_axis_acceleration = std::max(out_.peak_axis_acceleration, r.accel_max[i]);
    }
    if (r.first_stroke >= 0) flag(AxisStatus::stroke, k0 + r.first_stroke);
    if (r.first_speed >= 0) flag(AxisStatus::speed, k0 + r.first_speed);
    if (r.first_accel >= 0) flag(AxisStatus::acceleration, k0 + r.first_accel);
  }

  /// The pose of sample k (after or before axes() for it) with the axes in a. False when the
  /// pose could not be evaluated: the walk stops there.
  [[gnu::always_inline]] bool pose(std::int32_t k, const AxisStates& a, const SampleResult& ev) {
    if (ev.status == PoseStatus::unreachable) {
      acc_.fail(DesignStatus::unreachable, k);
      return false;
    }
    acc_.type1_sample(k, ev.type1_margin);
    if (ev.status == PoseStatus::type1_singular) {
      acc_.fail(DesignStatus::type1, k);
      return false;
    }
    if (ev.status == PoseStatus::type2_singular) {
      acc_.fail(DesignStatus::type2, k);
      return false;
    }
    acc_.sample(k, ev.tau, ev.type2_margin, ev.det_Jp);
    // Power of sample k: sum_i |tau_i thetadot_i|, then sum over the moving axes of |F_i sdot_i|.
    double power = 0.0;
    for (int i = 0; i < 3; ++i) power += std::abs(ev.tau(i) * ev.theta_dot(i));
    for (std::size_t i = 0; i < 3; ++i) {
      const double f = std::abs(ev.force(static_cast<int>(i)));
      peak_force_[i] = std::max(peak_force_[i], f);
      if (f > axis_limits_.max_force) flag(AxisStatus::force, k);
      if (moving_[i]) power += std::abs(ev.force(static_cast<int>(i)) * a[i].s_dot);
    }
    energy_ += trapezoid_weight(traj_.t, static_cast<std::size_t>(k)) * power;
    if (series_) {
      series_->s.emplace_back(a[0].s, a[1].s, a[2].s);
      series_->s_dot.emplace_back(a[0].s_dot, a[1].s_dot, a[2].s_dot);
      series_->s_ddot.emplace_back(a[0].s_ddot, a[1].s_ddot, a[2].s_ddot);
      series_->tau.push_back(ev.tau);
      series_->force.push_back(ev.force);
      series_->theta.push_back(ev.theta);
      series_->theta_dot.push_back(ev.theta_dot);
      series_->type1_margin.push_back(ev.type1_margin);
      series_->type2_margin.push_back(ev.type2_margin);
      series_->det_Jp.push_back(ev.det_Jp);
    }
    return true;
  }

  /// pose() for the samples k0 .. k0 + n - 1 of a kernel block, from lane j0 on, all of them
  /// regular with both margins above kSingularMargin (so ok) and no series kept (weight[j]: the
  /// trapezoid weight of lane j's sample): the same state. The minima, maxima, first samples,
  /// signs and powers in lanes (online_kernel::reduce_poses); the sums of squares and the
  /// energy here, in sample order (MetricsAccumulator::sample_block).
  void poses_block(std::int32_t k0, std::size_t n, const pose_kernel::PoseSummary& ps,
                   const pose_kernel::MovingSummary& ms, const pose_kernel::AxisBlock& ax, const double* weight,
                   std::size_t j0) {
    if (n == 0) return;
    online_kernel::PosesReduction& r = reduction_;
    online_kernel::reduce_poses(ps, ms, ax, weight, moving_, j0, n, pose_limits_, r);
    const double* const tau[3] = {ps.tau0 + j0, ps.tau1 + j0, ps.tau2 + j0};
    const MetricsAccumulator::BlockExtremes e{r.min_type1,
                                              r.min_type2,
                                              {r.peak_motor[0], r.peak_motor[1], r.peak_motor[2]},
                                              r.first_type1,
                                              r.first_type2,
                                              r.first_torque,
                                              r.positive};
    acc_.sample_block(k0, n, e, tau);
    for (std::size_t i = 0; i < 3; ++i) peak_force_[i] = std::max(peak_force_[i], r.peak_force[i]);
    if (r.first_force >= 0) flag(AxisStatus::force, k0 + r.first_force);
    double energy = energy_;
    for (std::size_t j = j0; j < j0 + n; ++j) energy += r.weighted_power[j];
    energy_ = energy;
  }

  OnlineMetrics finish() {
    between_samples();
    out_.design = acc_.finish();
    out_.evaluated = static_cast<std::int32_t>(acc_.count());
    if (!acc_.undefined() && acc_.count() > 0) {
      for (std::size_t i = 0; i < 3; ++i) out_.peak_force_axis[i] = peak_force_[i];
      out_.peak_force = std::max({peak_force_[0], peak_force_[1], peak_force_[2]});
      out_.energy = energy_;
    }
    for (std::size_t s = 1; s < first_axis_.size(); ++s) {
      if (first_axis_[s] >= 0) {
        out_.axis_status = static_cast<AxisStatus>(s);
        out_.axis_fail_sample = first_axis_[s];
        break;
      }
    }
    out_.design.feasible_modes = out_.design.feasible() ? 1 : 0;
    return out_;
  }

 private:
  /// The axes' speed and acceleration between the samples (the motion is the continuous path,
  /// whatever rate it is commanded at): peaks above the samples' are the peaks, and a limit
  /// broken only there fails at the sample before the largest excess.
  void between_samples() {
    if (moving_count_ == 0 || paths_.table == nullptr) return;
    for (std::size_t n = 0; n < moving_count_; ++n) {
      const std::size_t i = moving_axes_[n];
      const AxisPathTable::Extremes e =
          paths_.table->continuous_extremes(paths_.values[i], out_.peak_axis_speed, out_.peak_axis_acceleration);
      auto sample_before = [&](double t) {
        const auto it = std::upper_bound(traj_.t.begin(), traj_.t.end(), t);
        return static_cast<std::int32_t>(it == traj_.t.begin() ? 0 : (it - traj_.t.begin()) - 1);
      };
      if (e.speed_t >= 0.0) {
        out_.peak_axis_speed = e.speed;
        if (e.speed > axis_limits_.max_speed) flag(AxisStatus::speed, sample_before(e.speed_t));
      }
      if (e.accel_t >= 0.0) {
        out_.peak_axis_acceleration = e.accel;
        if (e.accel > axis_limits_.max_acceleration) flag(AxisStatus::acceleration, sample_before(e.accel_t));
      }
    }
  }

  /// The earliest sample of each condition (axes() visits a block axis by axis).
  void flag(AxisStatus s, std::int32_t k) {
    std::int32_t& f = first_axis_[static_cast<std::size_t>(s)];
    if (f < 0 || k < f) f = k;
  }

  const Design& design_;
  const SampledTrajectory& traj_;
  AxisPaths paths_;
  const AxisLimits& axis_limits_;
  OnlineSeries* series_;
  MetricsAccumulator acc_;
  OnlineMetrics out_;
  bool moving_[3] = {};
  std::array<std::size_t, 3> moving_axes_{};  ///< the axes that follow a path, in order
  std::size_t moving_count_ = 0;
  std::array<double, 3> half_stroke_{};
  std::array<std::int32_t, 5> first_axis_{};
  std::array<double, 3> peak_force_{0.0, 0.0, 0.0};
  double energy_ = 0.0;
  online_kernel::PoseLimits pose_limits_;
  online_kernel::AxisBounds bounds_;
  online_kernel::PosesReduction reduction_;
};

/// evaluate_pose_scalar at sample k with the axes in a (positions as the legs' offsets of d).
SampleResult scalar_sample(Design& d, const SampledTrajectory& traj, std::size_t k, WorkingMode mode,
                           const AxisStates& a) {
  AxisMotion axes;
  for (std::size_t i = 0; i < 3; ++i) {
    d.legs[i].offset = a[i].s;
    axes.s_dot(static_cast<int>(i)) = a[i].s_dot;
    axes.s_ddot(static_cast<int>(i)) = a[i].s_ddot;
  }
  return result_of(evaluate_pose_scalar(d, traj.p[k], traj.pdot[k], traj.pddot[k], mode, false, &axes));
}

}  // namespace

OnlineMetrics evaluate_online_scalar(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                                     const AxisPaths& paths, const StudyLimits& limits,
                                     const AxisLimits& axis_limits, OnlineSeries* series) {
  OnlineReducer reducer(design, traj, mode, paths, limits, axis_limits, series);
  Design d = design;  // offsets change per sample: a local copy (fixed-size, no heap)
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const AxisStates a = axis_states(design, paths, k);
    double s[3][kAxisBlockMax], s_dot[3][kAxisBlockMax], s_ddot[3][kAxisBlockMax];
    for (std::size_t i = 0; i < 3; ++i) s[i][0] = a[i].s, s_dot[i][0] = a[i].s_dot, s_ddot[i][0] = a[i].s_ddot;
    reducer.axes(static_cast<std::int32_t>(k), 1, s, s_dot, s_ddot);
    if (!reducer.pose(static_cast<std::int32_t>(k), a, scalar_sample(d, traj, k, mode, a))) break;
  }
  return reducer.finish();
}

OnlineMetrics evaluate_online(const Design& design, const SampledTrajectory& traj, WorkingMode mode,
                              const AxisPaths& paths, const StudyLimits& limits, const AxisLimits& axis_limits,
                              OnlineSeries* series, const TrajectoryLanes* trig) {
  using namespace pose_kernel;
  OnlineReducer reducer(design, traj, mode, paths, limits, axis_limits, series);
  const LegLanes lanes = pack_legs(design);
  const double* sigma = kModeSigns[mode.bits & 7U];
  Design d = design;  // for the scalar route's special cases
  PoseBlock block;
  AxisBlock axes;
  PoseSummary summary;
  MovingSummary moving;
  alignas(64) double weight[kBlock];  // the block's trapezoid weights
  // The paths' states a block at a time (AxisPathTable::at_block, at()'s bits for finite values).
  bool by_block = true;
  for (std::size_t i = 0; i < 3; ++i)
    for (const double v : paths.values[i]) by_block = by_block && std::isfinite(v);
  static_assert(kBlock <= AxisPathTable::kMaxBlock);
  // Blocks growing from 8 poses, so that a design that fails at once costs little.
  std::size_t batch = 8;
  for (std::size_t first = 0; first < traj.size(); first += batch, batch = std::min(2 * batch, kBlock)) {
    const std::size_t count = std::min(batch, traj.size() - first);
    block.count = count;
    for (std::size_t i = 0; i < 3; ++i) {
      if (paths.values[i].empty()) {
        std::fill_n(axes.s[i], count, design.legs[i].offset);
        std::fill_n(axes.s_dot[i], count, 0.0);
        std::fill_n(axes.s_ddot[i], count, 0.0);
      } else if (by_block) {
        paths.table->at_block(first, count, paths.values[i], axes.s[i], axes.s_dot[i], axes.s_ddot[i]);
      } else {
        for (std::size_t j = 0; j < count; ++j) {
          const AxisState a = paths.table->at(first + j, paths.values[i]);
          axes.s[i][j] = a.s, axes.s_dot[i][j] = a.s_dot, axes.s_ddot[i][j] = a.s_ddot;
        }
      }
    }
    // Lanes past count up to the next multiple of 8 hold the next samples or copies of the last
    // (evaluated, ignored); their axes repeat the last sample's.
    const std::size_t padded = std::min(kBlock, (count + 7) / 8 * 8);
    if (trig) {
      const auto copy = [&](const std::vector<double>& from, double* to) {
        std::copy_n(from.data() + first, padded, to);
      };
      copy(trig->x, block.x), copy(trig->y, block.y), copy(trig->cos_phi, block.cos_phi);
      copy(trig->sin_phi, block.sin_phi), copy(trig->xd, block.xd), copy(trig->yd, block.yd);
      copy(trig->phid, block.phid), copy(trig->xdd, block.xdd), copy(trig->ydd, block.ydd);
      copy(trig->phidd, block.phidd);
    } else {
      for (std::size_t j = 0; j < padded; ++j) {
        const std::size_t k = first + std::min(j, count - 1);
        block.x[j] = traj.p[k].x();
        block.y[j] = traj.p[k].y();
        block.cos_phi[j] = std::cos(traj.p[k].z());
        block.sin_phi[j] = std::sin(traj.p[k].z());
        block.xd[j] = traj.pdot[k].x();
        block.yd[j] = traj.pdot[k].y();
        block.phid[j] = traj.pdot[k].z();
        block.xdd[j] = traj.pddot[k].x();
        block.ydd[j] = traj.pddot[k].y();
        block.phidd[j] = traj.pddot[k].z();
      }
    }
    for (std::size_t j = count; j < padded; ++j) {
      for (std::size_t i = 0; i < 3; ++i) {
        axes.s[i][j] = axes.s[i][count - 1];
        axes.s_dot[i][j] = axes.s_dot[i][count - 1];
        axes.s_ddot[i][j] = axes.s_ddot[i][count - 1];
      }
    }
    evaluate_moving_poses(lanes, sigma, block, axes, summary, moving);
    if (!series) {
      for (std::size_t j = 0; j < padded; ++j) weight[j] = j < count ? trapezoid_weight(traj.t, first + j) : 0.0;
    }
    for (std::size_t j = 0; j < count; ++j) {
      if (!series) {
        // The run of samples from j on that the kernel solved, both margins above
        // kSingularMargin (ok), reduced together; then the one after it (if any) on its own.
        std::size_t e = j;
        while (e < count && summary.regular[e] != 0.0 && summary.type1_margin[e] > kSingularMargin &&
               summary.type2_margin[e] > kSingularMargin) {
          ++e;
        }
        reducer.poses_block(static_cast<std::int32_t>(first + j), e - j, summary, moving, axes, weight, j);
        if (e == count) break;
        j = e;
      }
      const std::size_t k = first + j;
      AxisStates a;
      for (std::size_t i = 0; i < 3; ++i) a[i] = AxisState{axes.s[i][j], axes.s_dot[i][j], axes.s_ddot[i][j]};
      SampleResult r;
      if (summary.regular[j] == 0.0) {
        // Out of reach, or a leg on its base or folded onto B: solve_leg's special cases.
        r = scalar_sample(d, traj, k, mode, a);
      } else {
        // evaluate_pose's order of precedence.
        r.type1_margin = summary.type1_margin[j];
        r.type2_margin = summary.type2_margin[j];
        r.det_Jp = summary.det_Jp[j];
        if (r.type1_margin <= kSingularMargin) {
          r.status = PoseStatus::type1_singular;
        } else if (r.type2_margin <= kSingularMargin) {
          r.status = PoseStatus::type2_singular;
        } else {
          r.status = PoseStatus::ok;
          r.tau = Vec3(summary.tau0[j], summary.tau1[j], summary.tau2[j]);
          r.force = Vec3(moving.force[0][j], moving.force[1][j], moving.force[2][j]);
          r.theta_dot = Vec3(moving.theta_dot[0][j], moving.theta_dot[1][j], moving.theta_dot[2][j]);
          if (series) {
            for (std::size_t i = 0; i < 3; ++i) {
              r.theta(static_cast<int>(i)) = std::atan2(moving.u_theta_y[i][j], moving.u_theta_x[i][j]);
            }
          }
        }
      }
      if (!reducer.pose(static_cast<std::int32_t>(k), a, r)) {
        reducer.axes(static_cast<std::int32_t>(first), j + 1, axes);
        return reducer.finish();
      }
    }
    reducer.axes(static_cast<std::int32_t>(first), count, axes);
  }
  return reducer.finish();
}

}  // namespace pkmx
