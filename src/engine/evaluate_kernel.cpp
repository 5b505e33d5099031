// The SIMD kernel of the per-leg-table route, compiled once per Highway target (foreach_target)
// and dispatched at run time. Every operation is the scalar route's (ModeRun::advance with
// Accumulator::sample in evaluate.cpp), in the same order, on independent lanes: no fused
// multiply-add (this file is compiled with -ffp-contract=off), compares written as the scalar
// std::min / std::max / if they stand for, so each target gives the scalar bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "engine/evaluate_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "engine/evaluate.hpp"
#include "engine/evaluate_kernel.hpp"

HWY_BEFORE_NAMESPACE();
namespace pkmx::kernel::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// (a0 b0 + a1 b1) + a2 b2: Eigen's order for a 3-vector dot product.
template <class V>
HWY_INLINE V Dot3(V a0, V a1, V a2, V b0, V b1, V b2) {
  return hn::Add(hn::Add(hn::Mul(a0, b0), hn::Mul(a1, b1)), hn::Mul(a2, b2));
}

void AdvanceTile(const TileInput& in, TileState& st, std::size_t lanes, std::size_t k_begin, std::size_t k_end,
                 bool bounded) {
  const hn::ScalableTag<double> d;
  using V = hn::Vec<decltype(d)>;
  const std::size_t N = hn::Lanes(d);
  const V one = hn::Set(d, 1.0), zero = hn::Zero(d);
  const V inv_length = hn::Set(d, in.inv_length);
  const V min_type2_margin = hn::Set(d, in.min_type2_margin);
  const V max_torque = hn::Set(d, in.max_torque);
  const V singular = hn::Set(d, in.singular_margin);
  HWY_ALIGN double buf[3][8][kTileLanes];

  for (std::size_t g = 0; g < lanes; g += N) {
    // Legs whose table is the same in every lane of the group are broadcast, the others gathered.
    bool uniform[3];
    for (int i = 0; i < 3; ++i) {
      uniform[i] = true;
      for (std::size_t l = 1; l < N; ++l) uniform[i] = uniform[i] && in.legs[i][g + l] == in.legs[i][g];
    }
    V sum_sq[3], peak_motor[3];
    for (int i = 0; i < 3; ++i) {
      sum_sq[i] = hn::Load(d, &st.sum_sq[i][g]);
      peak_motor[i] = hn::Load(d, &st.peak_motor[i][g]);
    }
    V peak = hn::Load(d, &st.peak[g]);
    V peak_sample = hn::Load(d, &st.peak_sample[g]);
    V peak_motor_index = hn::Load(d, &st.peak_motor_index[g]);
    V min_type2 = hn::Load(d, &st.min_type2[g]);
    V first_type2 = hn::Load(d, &st.first_type2[g]);
    V first_crossed = hn::Load(d, &st.first_crossed[g]);
    V first_torque = hn::Load(d, &st.first_torque[g]);
    V failed = hn::Load(d, &st.failed[g]);
    V last_positive = hn::Load(d, &st.last_positive[g]);
    V active = hn::Load(d, &st.active[g]);
    V count = hn::Load(d, &st.count[g]);
    const V bound = hn::Load(d, &st.bound[g]);
    V pruned = hn::Load(d, &st.pruned[g]);
    V next = hn::Load(d, &st.next[g]);
    if (hn::AllFalse(d, hn::Gt(active, zero))) continue;

    for (std::size_t k = k_begin; k < k_end; ++k) {
      const auto live = hn::Gt(active, zero);
      if (hn::AllFalse(d, live)) break;
      V f[3][8];
      for (int i = 0; i < 3; ++i) {
        if (uniform[i]) {
          const double* s = reinterpret_cast<const double*>(&in.legs[i][g][k]);
          for (int c = 0; c < 8; ++c) f[i][c] = hn::Set(d, s[c]);
        } else {
          for (std::size_t l = 0; l < N; ++l) {
            const double* s = reinterpret_cast<const double*>(&in.legs[i][g + l][k]);
            for (int c = 0; c < 8; ++c) buf[i][c][l] = s[c];
          }
          for (int c = 0; c < 8; ++c) f[i][c] = hn::Load(d, buf[i][c]);
        }
      }
      // Fields: jp[0..2], j_theta, force[0..2], row_norm (LegSample).
      const V* a = f[0];
      const V* b = f[1];
      const V* c = f[2];
      // r2 x r3 (Eigen's cross: (y z' - z y', z x' - x z', x y' - y x')).
      const V c1x = hn::Sub(hn::Mul(b[1], c[2]), hn::Mul(b[2], c[1]));
      const V c1y = hn::Sub(hn::Mul(b[2], c[0]), hn::Mul(b[0], c[2]));
      const V c1z = hn::Sub(hn::Mul(b[0], c[1]), hn::Mul(b[1], c[0]));
      const V det = Dot3(a[0], a[1], a[2], c1x, c1y, c1z);
      const V ratio = hn::Div(hn::Mul(hn::Abs(det), inv_length), hn::Mul(hn::Mul(a[7], b[7]), c[7]));
      const V type2 = hn::IfThenElse(hn::Lt(ratio, one), ratio, one);
      const V ks = hn::Set(d, static_cast<double>(k));
      // A singular sample ends the lane: recorded, nothing else of it counts.
      const auto sing = hn::And(live, hn::Le(type2, singular));
      failed = hn::IfThenElse(sing, ks, failed);
      first_type2 = hn::IfThenElse(hn::And(sing, hn::Lt(first_type2, zero)), ks, first_type2);
      active = hn::IfThenElse(sing, zero, active);
      const auto on = hn::AndNot(sing, live);
      if (hn::AllFalse(d, on)) continue;

      // F = platform + legs 1, 2, 3, in that order.
      const Vec3& p = in.platform_force[k];
      const V Fx = hn::Add(hn::Add(hn::Add(hn::Set(d, p.x()), a[4]), b[4]), c[4]);
      const V Fy = hn::Add(hn::Add(hn::Add(hn::Set(d, p.y()), a[5]), b[5]), c[5]);
      const V Fz = hn::Add(hn::Add(hn::Add(hn::Set(d, p.z()), a[6]), b[6]), c[6]);
      const V inv_det = hn::Div(one, det);
      // r3 x r1 and r1 x r2.
      const V c2x = hn::Sub(hn::Mul(c[1], a[2]), hn::Mul(c[2], a[1]));
      const V c2y = hn::Sub(hn::Mul(c[2], a[0]), hn::Mul(c[0], a[2]));
      const V c2z = hn::Sub(hn::Mul(c[0], a[1]), hn::Mul(c[1], a[0]));
      const V c3x = hn::Sub(hn::Mul(a[1], b[2]), hn::Mul(a[2], b[1]));
      const V c3y = hn::Sub(hn::Mul(a[2], b[0]), hn::Mul(a[0], b[2]));
      const V c3z = hn::Sub(hn::Mul(a[0], b[1]), hn::Mul(a[1], b[0]));
      V tau[3];
      tau[0] = hn::Mul(hn::Mul(a[3], Dot3(c1x, c1y, c1z, Fx, Fy, Fz)), inv_det);
      tau[1] = hn::Mul(hn::Mul(b[3], Dot3(c2x, c2y, c2z, Fx, Fy, Fz)), inv_det);
      tau[2] = hn::Mul(hn::Mul(c[3], Dot3(c3x, c3y, c3z, Fx, Fy, Fz)), inv_det);

      // Accumulator::sample.
      min_type2 = hn::IfThenElse(hn::And(on, hn::Lt(type2, min_type2)), type2, min_type2);
      first_type2 =
          hn::IfThenElse(hn::And(on, hn::And(hn::Lt(type2, min_type2_margin), hn::Lt(first_type2, zero))), ks,
                         first_type2);
      const V positive = hn::IfThenElse(hn::Gt(det, zero), one, zero);
      if (k > 0) {
        const auto crossed = hn::And(on, hn::And(hn::Ne(positive, last_positive), hn::Lt(first_crossed, zero)));
        first_crossed = hn::IfThenElse(crossed, ks, first_crossed);
      }
      last_positive = hn::IfThenElse(on, positive, last_positive);
      for (int i = 0; i < 3; ++i) {
        const V abs_tau = hn::Abs(tau[i]);
        sum_sq[i] = hn::IfThenElse(on, hn::Add(sum_sq[i], hn::Mul(tau[i], tau[i])), sum_sq[i]);
        peak_motor[i] = hn::IfThenElse(hn::And(on, hn::Lt(peak_motor[i], abs_tau)), abs_tau, peak_motor[i]);
        const auto higher = hn::And(on, hn::Gt(abs_tau, peak));
        peak = hn::IfThenElse(higher, abs_tau, peak);
        peak_sample = hn::IfThenElse(higher, ks, peak_sample);
        peak_motor_index = hn::IfThenElse(higher, hn::Set(d, static_cast<double>(i)), peak_motor_index);
        first_torque = hn::IfThenElse(
            hn::And(on, hn::And(hn::Gt(abs_tau, max_torque), hn::Lt(first_torque, zero))), ks, first_torque);
      }
      count = hn::IfThenElse(on, hn::Add(count, one), count);
      if (bounded) {
        const auto flagged = hn::And(
            on, hn::Or(hn::Ge(first_type2, zero), hn::Or(hn::Ge(first_crossed, zero), hn::Ge(first_torque, zero))));
        next = hn::IfThenElse(flagged, hn::Set(d, static_cast<double>(k + 1)), next);
        active = hn::IfThenElse(flagged, zero, active);
        pruned = hn::IfThenElse(hn::And(hn::AndNot(flagged, on), hn::Gt(peak, bound)), one, pruned);
      }
    }
    if (bounded) next = hn::IfThenElse(hn::Gt(active, zero), hn::Set(d, static_cast<double>(k_end)), next);
    hn::Store(pruned, d, &st.pruned[g]);
    hn::Store(next, d, &st.next[g]);
    for (int i = 0; i < 3; ++i) {
      hn::Store(sum_sq[i], d, &st.sum_sq[i][g]);
      hn::Store(peak_motor[i], d, &st.peak_motor[i][g]);
    }
    hn::Store(peak, d, &st.peak[g]);
    hn::Store(peak_sample, d, &st.peak_sample[g]);
    hn::Store(peak_motor_index, d, &st.peak_motor_index[g]);
    hn::Store(min_type2, d, &st.min_type2[g]);
    hn::Store(first_type2, d, &st.first_type2[g]);
    hn::Store(first_crossed, d, &st.first_crossed[g]);
    hn::Store(first_torque, d, &st.first_torque[g]);
    hn::Store(failed, d, &st.failed[g]);
    hn::Store(last_positive, d, &st.last_positive[g]);
    hn::Store(active, d, &st.active[g]);
    hn::Store(count, d, &st.count[g]);
  }
}

const char* TargetName() { return hwy::TargetName(HWY_TARGET); }

}  // namespace pkmx::kernel::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pkmx::kernel {

HWY_EXPORT(AdvanceTile);
HWY_EXPORT(TargetName);

void advance_tile(const TileInput& in, TileState& st, std::size_t lanes, std::size_t k_begin, std::size_t k_end,
                  bool bounded) {
  HWY_DYNAMIC_DISPATCH(AdvanceTile)(in, st, lanes, k_begin, k_end, bounded);
}

const char* dispatch_target_name() { return HWY_DYNAMIC_DISPATCH(TargetName)(); }

}  // namespace pkmx::kernel
#endif
