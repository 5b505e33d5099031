#pragma once
/// @file accumulator.hpp
/// The reduction of per-sample results to DesignMetrics (peak and RMS torques, margins, the
/// first sample of each condition, the status), shared by every route that walks a design's
/// samples: the offline per-pose route and the per-leg tables (engine/evaluate.cpp), and the
/// online routes (engine/online.cpp), so that none of them can drift from the others.
/// Samples are given in increasing order.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "core/model.hpp"
#include "engine/evaluate_kernel.hpp"
#include "engine/metrics.hpp"
#include "job/job.hpp"

namespace pkmx {

/// Reduces samples to DesignMetrics: type1_sample then (when the pose could be solved) sample()
/// for each sample in order, fail() at the first that cannot be evaluated, then finish().
class MetricsAccumulator {
 public:
  MetricsAccumulator(const StudyLimits& limits, WorkingMode mode) : limits_(limits) {
    m_.mode = mode.bits;
    first_.fill(-1);
    peak_motor_.fill(0.0);
    sum_sq_.fill(0.0);
  }

  void flag(DesignStatus s, std::int32_t sample) {
    std::int32_t& f = first_[static_cast<std::size_t>(s)];
    if (f < 0 || sample < f) f = sample;
    flagged_ = true;
  }
  /// Takes over lane l of the SIMD kernel's state (evaluate_kernel.hpp), which did this
  /// accumulator's sample() for every sample from `start`.
  void absorb(const kernel::TileState& st, std::size_t l, std::size_t start) {
    if (st.first_type2[l] < kernel::kNone) flag(DesignStatus::type2, static_cast<std::int32_t>(st.first_type2[l]));
    if (st.first_crossed[l] < kernel::kNone)
      flag(DesignStatus::type2_crossed, static_cast<std::int32_t>(st.first_crossed[l]));
    if (st.first_torque[l] < kernel::kNone)
      flag(DesignStatus::torque_limit, static_cast<std::int32_t>(st.first_torque[l]));
    if (st.failed[l] < kernel::kNone) undefined_ = true;
    min_type2_ = st.min_type2[l];
    peak_ = st.peak[l];
    m_.peak_sample = static_cast<std::int32_t>(st.peak_sample[l]);
    m_.peak_motor = static_cast<std::int8_t>(st.peak_motor_index[l]);
    for (std::size_t i = 0; i < 3; ++i) {
      sum_sq_[i] = st.sum_sq[i][l];
      peak_motor_[i] = st.peak_motor[i][l];
    }
    last_positive_ = st.last_positive[l] > 0.0;
    count_ = static_cast<std::int64_t>(st.next[l]) - static_cast<std::int64_t>(start);
  }

  /// Some condition of infeasibility holds at some sample seen so far.
  bool flagged() const { return flagged_; }
  /// The running peak |tau| over the samples seen so far (-1 before the first).
  double peak() const { return peak_; }
  /// Samples reduced by sample() (or absorbed) so far.
  std::int64_t count() const { return count_; }
  /// Some sample could not be evaluated (fail): the torque metrics are undefined.
  bool undefined() const { return undefined_; }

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

  /// The order-independent part of a block of samples, computed elsewhere (in SIMD lanes,
  /// online_kernel::reduce_poses): the minima of the margins, max |tau_i| (from -inf), the
  /// first sample of each condition as an offset from k0 (-1: none), and bit j set where
  /// det J_p > 0 at sample k0 + j.
  struct BlockExtremes {
    double min_type1, min_type2;
    double peak_motor[3];
    std::int32_t first_type1, first_type2, first_torque;
    std::uint64_t positive;
  };
  /// type1_sample then sample() for the samples k0 .. k0 + n - 1 (n <= 64), all evaluated, with
  /// margins that are not NaN (both above kSingularMargin), tau_i of sample k0 + j in tau[i][j],
  /// the block's order-independent part given: the same state as the calls one by one. The
  /// sums of squares here, in sample order; the peak's place in (sample, motor) order.
  void sample_block(std::int32_t k0, std::size_t n, const BlockExtremes& e, const double* const (&tau)[3]) {
    if (n == 0) return;
    m_.min_type1_margin = std::isnan(m_.min_type1_margin) ? e.min_type1 : std::min(m_.min_type1_margin, e.min_type1);
    min_type2_ = std::min(min_type2_, e.min_type2);
    if (e.first_type1 >= 0) flag(DesignStatus::type1, k0 + e.first_type1);
    if (e.first_type2 >= 0) flag(DesignStatus::type2, k0 + e.first_type2);
    if (e.first_torque >= 0) flag(DesignStatus::torque_limit, k0 + e.first_torque);
    // sample()'s sign test: bit j of `changed` where the sign at k0 + j differs from the one
    // before (last_positive_ for j = 0), not at sample 0.
    const std::uint64_t all = n < 64 ? (std::uint64_t{1} << n) - 1 : ~std::uint64_t{0};
    std::uint64_t changed = (e.positive ^ ((e.positive << 1) | (last_positive_ ? 1U : 0U))) & all;
    if (k0 == 0) changed &= ~std::uint64_t{1};
    if (changed != 0) flag(DesignStatus::type2_crossed, k0 + static_cast<std::int32_t>(std::countr_zero(changed)));
    last_positive_ = ((e.positive >> (n - 1)) & 1U) != 0;
    double sum[3] = {sum_sq_[0], sum_sq_[1], sum_sq_[2]};
    for (std::size_t j = 0; j < n; ++j) {
      for (std::size_t i = 0; i < 3; ++i) sum[i] += tau[i][j] * tau[i][j];
    }
    for (std::size_t i = 0; i < 3; ++i) {
      sum_sq_[i] = sum[i];
      peak_motor_[i] = std::max(peak_motor_[i], e.peak_motor[i]);
    }
    locate_peak(k0, n, std::max(std::max(e.peak_motor[0], e.peak_motor[1]), e.peak_motor[2]), tau);
    count_ += static_cast<std::int64_t>(n);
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
  /// sample()'s `a > peak_` in (sample, motor) order keeps the first place of the largest value
  /// when it exceeds the peak so far: found here only then (top: the block's largest |tau_i|).
  void locate_peak(std::int32_t k0, std::size_t n, double top, const double* const (&tau)[3]) {
    if (top > peak_) {
      for (std::size_t j = 0; j < n && top > peak_; ++j) {
        for (std::size_t i = 0; i < 3; ++i) {
          if (std::abs(tau[i][j]) == top) {
            peak_ = top;
            m_.peak_sample = k0 + static_cast<std::int32_t>(j);
            m_.peak_motor = static_cast<std::int8_t>(i);
            break;
          }
        }
      }
    }
  }

  const StudyLimits& limits_;
  DesignMetrics m_;
  std::array<std::int32_t, kDesignStatusCount> first_{};
  std::array<double, 3> peak_motor_{}, sum_sq_{};
  double peak_ = -1.0;
  double min_type2_ = 1.0;
  bool last_positive_ = false;
  bool undefined_ = false;
  bool flagged_ = false;
  std::int64_t count_ = 0;
};

}  // namespace pkmx
