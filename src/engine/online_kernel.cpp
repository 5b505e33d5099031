// The order-independent part of the online evaluation's reduction (online_kernel.hpp), compiled
// once per Highway target (foreach_target) and dispatched at run time. The compares are those of
// the scalar route (std::min(a, b) = b < a ? b : a, std::max(a, b) = a < b ? b : a, the limits'
// `>` and `<`), the power's products and sums its own in its order, on independent lanes; no
// fused multiply-add (this file is compiled with -ffp-contract=off).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "engine/online_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <cstring>
#include <limits>

#include "engine/online_kernel.hpp"

HWY_BEFORE_NAMESPACE();
namespace pkmx::online_kernel::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<double>;
using V = hn::Vec<D>;
using M = hn::Mask<D>;
using pose_kernel::kBlock;

// acc = std::max(acc, a) where in, acc = std::min(acc, a) where in.
HWY_INLINE V MaxWhere(M in, V acc, V a) { return hn::IfThenElse(hn::And(in, hn::Lt(acc, a)), a, acc); }
HWY_INLINE V MinWhere(M in, V acc, V a) { return hn::IfThenElse(hn::And(in, hn::Lt(a, acc)), a, acc); }

// The lanes' maximum (minimum) as std::max (std::min) from the first lane on.
HWY_INLINE double StdMaxOfLanes(D d, V v) {
  alignas(64) double lanes[hn::MaxLanes(D())];
  hn::Store(v, d, lanes);
  double r = lanes[0];
  for (std::size_t l = 1; l < hn::Lanes(d); ++l) r = r < lanes[l] ? lanes[l] : r;
  return r;
}
HWY_INLINE double StdMinOfLanes(D d, V v) {
  alignas(64) double lanes[hn::MaxLanes(D())];
  hn::Store(v, d, lanes);
  double r = lanes[0];
  for (std::size_t l = 1; l < hn::Lanes(d); ++l) r = lanes[l] < r ? lanes[l] : r;
  return r;
}

// first = the first lane of group g (as an offset from j0) where m holds, if none before.
HWY_INLINE void FirstWhere(D d, M m, std::size_t g, std::size_t j0, std::int32_t& first) {
  if (first >= 0) return;
  const intptr_t l = hn::FindFirstTrue(d, m);
  if (l >= 0) first = static_cast<std::int32_t>(g + static_cast<std::size_t>(l) - j0);
}

// The lanes of group g in [lo, hi).
HWY_INLINE M LanesIn(D d, std::size_t g, std::size_t lo, std::size_t hi) {
  const V j = hn::Iota(d, static_cast<double>(g));
  return hn::And(hn::Ge(j, hn::Set(d, static_cast<double>(lo))), hn::Lt(j, hn::Set(d, static_cast<double>(hi))));
}

void ReducePoses(const pose_kernel::PoseSummary& ps, const pose_kernel::MovingSummary& ms,
                 const pose_kernel::AxisBlock& axes, const double* weight, const bool (&moving)[3], std::size_t j0,
                 std::size_t n, const PoseLimits& limits, PosesReduction& out) {
  const D d;
  const std::size_t N = hn::Lanes(d);
  const V inf = hn::Set(d, std::numeric_limits<double>::infinity()), neg_inf = hn::Neg(inf), zero = hn::Zero(d);
  const V min_type1 = hn::Set(d, limits.min_type1), min_type2 = hn::Set(d, limits.min_type2);
  const V max_torque = hn::Set(d, limits.max_torque), max_force = hn::Set(d, limits.max_force);
  const double* const tau[3] = {ps.tau0, ps.tau1, ps.tau2};
  V m1 = inf, m2 = inf, peak_motor[3] = {neg_inf, neg_inf, neg_inf}, peak_force[3] = {neg_inf, neg_inf, neg_inf};
  out.first_type1 = out.first_type2 = out.first_torque = out.first_force = -1;
  std::uint64_t positive = 0;
  const std::size_t end = j0 + n;
  for (std::size_t g = j0 / N * N; g < end; g += N) {
    const M in = LanesIn(d, g, j0, end);
    const V t1 = hn::Load(d, ps.type1_margin + g), t2 = hn::Load(d, ps.type2_margin + g);
    m1 = MinWhere(in, m1, t1);
    m2 = MinWhere(in, m2, t2);
    FirstWhere(d, hn::And(in, hn::Lt(t1, min_type1)), g, j0, out.first_type1);
    FirstWhere(d, hn::And(in, hn::Lt(t2, min_type2)), g, j0, out.first_type2);
    alignas(8) std::uint8_t bits[8] = {};
    hn::StoreMaskBits(d, hn::And(in, hn::Gt(hn::Load(d, ps.det_Jp + g), zero)), bits);
    std::uint64_t b = 0;
    std::memcpy(&b, bits, sizeof(b));
    if (N < 64) b &= (std::uint64_t{1} << N) - 1;
    positive |= g >= j0 ? b << (g - j0) : b >> (j0 - g);
    V power = zero;
    M over_torque = hn::FirstN(d, 0), over_force = hn::FirstN(d, 0);
    for (std::size_t i = 0; i < 3; ++i) {
      const V t = hn::Load(d, tau[i] + g), a = hn::Abs(t);
      peak_motor[i] = MaxWhere(in, peak_motor[i], a);
      over_torque = hn::Or(over_torque, hn::Gt(a, max_torque));
      power = hn::Add(power, hn::Abs(hn::Mul(t, hn::Load(d, ms.theta_dot[i] + g))));
    }
    for (std::size_t i = 0; i < 3; ++i) {
      const V force = hn::Load(d, ms.force[i] + g), f = hn::Abs(force);
      peak_force[i] = MaxWhere(in, peak_force[i], f);
      over_force = hn::Or(over_force, hn::Gt(f, max_force));
      if (moving[i]) power = hn::Add(power, hn::Abs(hn::Mul(force, hn::Load(d, axes.s_dot[i] + g))));
    }
    FirstWhere(d, hn::And(in, over_torque), g, j0, out.first_torque);
    FirstWhere(d, hn::And(in, over_force), g, j0, out.first_force);
    hn::Store(hn::Mul(hn::Load(d, weight + g), power), d, out.weighted_power + g);
  }
  out.min_type1 = StdMinOfLanes(d, m1);
  out.min_type2 = StdMinOfLanes(d, m2);
  for (std::size_t i = 0; i < 3; ++i) {
    out.peak_motor[i] = StdMaxOfLanes(d, peak_motor[i]);
    out.peak_force[i] = StdMaxOfLanes(d, peak_force[i]);
  }
  out.positive = n < 64 ? positive & ((std::uint64_t{1} << n) - 1) : positive;
}

void ReduceAxes(const pose_kernel::AxisBlock& axes, const bool (&moving)[3], std::size_t n, const AxisBounds& bounds,
                AxesReduction& out) {
  const D d;
  const std::size_t N = hn::Lanes(d);
  const V neg_inf = hn::Set(d, -std::numeric_limits<double>::infinity());
  const V tol = hn::Set(d, 1e-12), max_speed = hn::Set(d, bounds.max_speed);
  const V max_accel = hn::Set(d, bounds.max_acceleration);
  out.first_stroke = out.first_speed = out.first_accel = -1;
  for (std::size_t i = 0; i < 3; ++i) {
    out.excess_max[i] = out.speed_max[i] = out.accel_max[i] = -std::numeric_limits<double>::infinity();
    if (!moving[i]) continue;
    const V half = hn::Set(d, bounds.half_stroke[i]);
    V excess_max = neg_inf, speed_max = neg_inf, accel_max = neg_inf;
    std::int32_t stroke = -1, speed = -1, accel = -1;
    for (std::size_t g = 0; g < n; g += N) {
      const M in = LanesIn(d, g, 0, n);
      const V excess = hn::Sub(hn::Abs(hn::Load(d, axes.s[i] + g)), half);
      const V v = hn::Abs(hn::Load(d, axes.s_dot[i] + g)), a = hn::Abs(hn::Load(d, axes.s_ddot[i] + g));
      excess_max = MaxWhere(in, excess_max, excess);
      speed_max = MaxWhere(in, speed_max, v);
      accel_max = MaxWhere(in, accel_max, a);
      FirstWhere(d, hn::And(in, hn::Gt(excess, tol)), g, 0, stroke);
      FirstWhere(d, hn::And(in, hn::Gt(v, max_speed)), g, 0, speed);
      FirstWhere(d, hn::And(in, hn::Gt(a, max_accel)), g, 0, accel);
    }
    out.excess_max[i] = StdMaxOfLanes(d, excess_max);
    out.speed_max[i] = StdMaxOfLanes(d, speed_max);
    out.accel_max[i] = StdMaxOfLanes(d, accel_max);
    const auto earliest = [](std::int32_t& first, std::int32_t f) {
      if (f >= 0 && (first < 0 || f < first)) first = f;
    };
    earliest(out.first_stroke, stroke);
    earliest(out.first_speed, speed);
    earliest(out.first_accel, accel);
  }
}

}  // namespace pkmx::online_kernel::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pkmx::online_kernel {

HWY_EXPORT(ReducePoses);
HWY_EXPORT(ReduceAxes);

void reduce_poses(const pose_kernel::PoseSummary& ps, const pose_kernel::MovingSummary& ms,
                  const pose_kernel::AxisBlock& axes, const double* weight, const bool (&moving)[3], std::size_t j0,
                  std::size_t n, const PoseLimits& limits, PosesReduction& out) {
  HWY_DYNAMIC_DISPATCH(ReducePoses)(ps, ms, axes, weight, moving, j0, n, limits, out);
}

void reduce_axes(const pose_kernel::AxisBlock& axes, const bool (&moving)[3], std::size_t n, const AxisBounds& bounds,
                 AxesReduction& out) {
  HWY_DYNAMIC_DISPATCH(ReduceAxes)(axes, moving, n, bounds, out);
}

}  // namespace pkmx::online_kernel
#endif
