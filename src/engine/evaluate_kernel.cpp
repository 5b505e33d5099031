// The SIMD kernel of the per-leg-table route, compiled once per Highway target (foreach_target)
// and dispatched at run time. Every operation is the scalar route's (ModeRun::full_sample with
// MetricsAccumulator::sample in accumulator.hpp), in the same order, on independent lanes: no fused
// multiply-add (this file is compiled with -ffp-contract=off), compares written as the scalar
// std::min / std::max / if they stand for, so each target gives the scalar bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "engine/evaluate_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>

#include "engine/evaluate_kernel.hpp"

HWY_BEFORE_NAMESPACE();
namespace pkmx::kernel::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::ScalableTag<double>;
using V = hn::Vec<D>;
using M = hn::Mask<D>;
using DI = hn::RebindToSigned<D>;
static_assert(HWY_MAX_BYTES / sizeof(double) <= kMaxVectorLanes, "LegTables' rows are extended for 8 lanes");
static_assert(kTileLanes % (HWY_MAX_BYTES / sizeof(double)) == 0);

// How a leg's fields reach the lanes of a group (N consecutive lanes of the tile). Consecutive
// design points differ mostly in leg 3's offset (the innermost axis), leg 2's changes where leg 3
// wraps around, leg 1's where leg 2 does, so almost every group is one of the first three kinds:
enum class Kind {
  same,    // every lane has the same offset: a broadcast
  run,     // lane l has offset first + l (cyclically, also past more than one wrap where the grid has
           // fewer offsets than lanes): one unaligned load (rows are extended cyclically)
  window,  // lane l has offset first + perm[l] (cyclically), perm[l] < N: one load and a lane permutation
  gather,  // anything else (design points in no particular order)
  any,     // decided at run time per leg (groups of no common pattern)
};

struct LegLoad {
  const double* base = nullptr;
  std::size_t stride = 0;
  std::size_t first = 0;
  Kind kind = Kind::gather;
  HWY_ALIGN std::int64_t perm[kMaxVectorLanes] = {};
  HWY_ALIGN std::int64_t index[kMaxVectorLanes] = {};  ///< offset - first
};

LegLoad Classify(const TileInput& in, int leg, std::size_t g, std::size_t N) {
  LegLoad L;
  const auto i = static_cast<std::size_t>(leg);
  L.base = in.legs[i];
  L.stride = in.stride[i];
  const auto n = static_cast<std::int64_t>(in.count[i]);
  const std::int64_t w = in.index[i][g];
  bool same = true, run = true, window = true;
  for (std::size_t l = 0; l < N; ++l) {
    const std::int64_t x = in.index[i][g + l];
    const std::int64_t o = ((x - w) % n + n) % n;
    same = same && o == 0;
    run = run && o == static_cast<std::int64_t>(l) % n;
    window = window && o < static_cast<std::int64_t>(N);
    L.perm[l] = o;
    L.index[l] = x - w;
  }
  const bool fits = static_cast<std::size_t>(w) + N <= L.stride;
  L.first = static_cast<std::size_t>(w);
  L.kind = same ? Kind::same : (run && fits) ? Kind::run : (window && fits) ? Kind::window : Kind::gather;
  return L;
}

using Idx = decltype(hn::SetTableIndices(D(), static_cast<const std::int64_t*>(nullptr)));

// A field of a leg for the group's lanes; p points at the entry of offset `first` in its row.
template <Kind K>
HWY_INLINE V Field(D d, Kind kind, const double* p, Idx perm, hn::Vec<DI> index) {
  if constexpr (K == Kind::same) {
    return hn::Set(d, *p);
  } else if constexpr (K == Kind::run) {
    return hn::LoadU(d, p);
  } else if constexpr (K == Kind::window) {
    return hn::TableLookupLanes(hn::LoadU(d, p), perm);
  } else if constexpr (K == Kind::gather) {
    return hn::GatherIndex(d, p, index);
  } else {
    switch (kind) {
      case Kind::same: return Field<Kind::same>(d, kind, p, perm, index);
      case Kind::run: return Field<Kind::run>(d, kind, p, perm, index);
      case Kind::window: return Field<Kind::window>(d, kind, p, perm, index);
      default: return Field<Kind::gather>(d, kind, p, perm, index);
    }
  }
}

// (a0 b0 + a1 b1) + a2 b2: Eigen's order for a 3-vector dot product.
HWY_INLINE V Dot3(V a0, V a1, V a2, V b0, V b1, V b2) {
  return hn::Add(hn::Add(hn::Mul(a0, b0), hn::Mul(a1, b1)), hn::Mul(a2, b2));
}

// The terms of one sample that depend on legs 1 and 2 (and the platform) alone, for groups in
// which both legs are the same in every lane (most groups: leg 3 is the fast axis): computed once
// per tile and range of samples, with the operations of the per-lane route in its order, and
// shared by the groups with those legs. The buffer of rows is declared HWY_ALIGN (cache lines);
// the type itself asks for no more than its doubles, as GCC's AddressSanitizer frames do not
// always give a 16 KiB local array more than 32-byte alignment (UBSan then reports every use).
struct SharedRow {
  double a[4];       // leg 1: jp[0..2], j_theta
  double b[4];       // leg 2: jp[0..2], j_theta
  double norms_ab;   // row_norm_1 row_norm_2
  double force[3];   // (platform + F_1) + F_2
  double c3[3];      // r1 x r2
  double pad;
};
inline constexpr std::size_t kSharedSamples = 128;

void FillShared(const TileInput& in, const LegLoad (&L)[3], std::size_t k_begin, std::size_t k_end, SharedRow* out) {
  for (std::size_t k = k_begin; k < k_end; ++k) {
    const double* pa = L[0].base + k * 8 * L[0].stride + L[0].first;
    const double* pb = L[1].base + k * 8 * L[1].stride + L[1].first;
    const auto fa = [&](std::size_t c) { return pa[c * L[0].stride]; };
    const auto fb = [&](std::size_t c) { return pb[c * L[1].stride]; };
    SharedRow& r = out[k - k_begin];
    for (std::size_t c = 0; c < 4; ++c) {
      r.a[c] = fa(c);
      r.b[c] = fb(c);
    }
    r.norms_ab = fa(7) * fb(7);
    const Vec3& p = in.platform_force[k];
    r.force[0] = (p.x() + fa(4)) + fb(4);
    r.force[1] = (p.y() + fa(5)) + fb(5);
    r.force[2] = (p.z() + fa(6)) + fb(6);
    r.c3[0] = fa(1) * fb(2) - fa(2) * fb(1);
    r.c3[1] = fa(2) * fb(0) - fa(0) * fb(2);
    r.c3[2] = fa(0) * fb(1) - fa(1) * fb(0);
    r.pad = 0.0;
  }
}

// The state of a group's lanes (TileState's fields of lanes [g, g + N)) while it runs.
struct Lanes {
  V sum_sq[3], peak_motor[3];
  V peak, peak_sample, peak_motor_index, min_type2;
  V first_type2, first_crossed, first_torque, failed, next, pruned, bound;
  M live, last_positive;
};

// Samples [k, k_end) of a group. With kAllLive (every lane live on entry), lanes are not masked:
// it returns at the first sample where a lane would stop, before that sample where it is
// singular (the masked form redoes it), after it where it is flagged (bounded). The masked form
// runs to k_end or until no lane is live. Returns the first sample not done.
// With kShared, legs 1 and 2 are the same in every lane and their terms come from `shared`
// (entry 0 for sample k_shared).
template <Kind K0, Kind K1, Kind K2, bool kSameStride, bool kShared, bool kAllLive>
HWY_INLINE std::size_t Steps(const TileInput& in, const LegLoad (&L)[3], const SharedRow* shared,
                             std::size_t k_shared, Lanes& s, std::size_t k, std::size_t k_end, bool bounded) {
  const D d;
  const DI di;
  const V one = hn::Set(d, 1.0), zero = hn::Zero(d);
  const V inv_length = hn::Set(d, in.inv_length);
  const V min_type2_margin = hn::Set(d, in.min_type2_margin);
  const V max_torque = hn::Set(d, in.max_torque);
  const V singular = hn::Set(d, in.singular_margin);
  const Idx pa = hn::SetTableIndices(d, L[0].perm), pb = hn::SetTableIndices(d, L[1].perm),
            pc = hn::SetTableIndices(d, L[2].perm);
  const hn::Vec<DI> ia = hn::Load(di, L[0].index), ib = hn::Load(di, L[1].index), ic = hn::Load(di, L[2].index);
  // Each leg's entry of offset `first` in the row of field 0 of sample k; field c is c strides on.
  // With kSameStride the legs share their strides' multiples (fewer registers for addresses).
  const std::size_t sa = L[0].stride, sb = kSameStride ? sa : L[1].stride, sc = kSameStride ? sa : L[2].stride;
  const double* qa = L[0].base + k * 8 * sa + L[0].first;
  const double* qb = L[1].base + k * 8 * sb + L[1].first;
  const double* qc = L[2].base + k * 8 * sc + L[2].first;
  const Kind ka = L[0].kind, kb = L[1].kind, kc = L[2].kind;
  const auto fa = [&](std::size_t c) { return Field<K0>(d, ka, qa + c * sa, pa, ia); };
  const auto fb = [&](std::size_t c) { return Field<K1>(d, kb, qb + c * sb, pb, ib); };
  const auto fc = [&](std::size_t c) { return Field<K2>(d, kc, qc + c * sc, pc, ic); };
  // `live` where the lanes may differ, nothing (all lanes) in the unmasked form.
  const auto on = [&](M m) { return kAllLive ? m : hn::And(s.live, m); };
  const auto keep = [&](V updated, V old) { return kAllLive ? updated : hn::IfThenElse(s.live, updated, old); };

  const SharedRow* sh = kShared ? shared + (k - k_shared) : nullptr;
  // Leg 1's and leg 2's field c (c < 4), and the terms of legs 1 and 2 alone.
  const auto ga = [&](std::size_t c) { return kShared ? hn::Set(d, sh->a[c]) : fa(c); };
  const auto gb = [&](std::size_t c) { return kShared ? hn::Set(d, sh->b[c]) : fb(c); };

  for (; k < k_end; ++k, qa += 8 * sa, qb += 8 * sb, qc += 8 * sc, sh += kShared ? 1 : 0) {
    // Fields: jp[0..2], j_theta, force[0..2], row_norm (LegSample). a, b, c: legs 1, 2, 3.
    const V a0 = ga(0), a1 = ga(1), a2 = ga(2);
    const V b0 = gb(0), b1 = gb(1), b2 = gb(2);
    const V c0 = fc(0), c1 = fc(1), c2 = fc(2);
    // r2 x r3 (Eigen's cross: (y z' - z y', z x' - x z', x y' - y x')).
    const V c1x = hn::Sub(hn::Mul(b1, c2), hn::Mul(b2, c1));
    const V c1y = hn::Sub(hn::Mul(b2, c0), hn::Mul(b0, c2));
    const V c1z = hn::Sub(hn::Mul(b0, c1), hn::Mul(b1, c0));
    const V det = Dot3(a0, a1, a2, c1x, c1y, c1z);
    const V norms = hn::Mul(kShared ? hn::Set(d, sh->norms_ab) : hn::Mul(fa(7), fb(7)), fc(7));
    const V ratio = hn::Div(hn::Mul(hn::Abs(det), inv_length), norms);
    // std::min(1.0, ratio) = ratio < 1 ? ratio : 1, which is Min(ratio, 1) on every target (x86's
    // min returns its second operand for NaN and for equal operands, Highway's scalar Min too).
    const V type2 = hn::Min(ratio, one);
    const V ks = hn::Set(d, static_cast<double>(k));
    // A singular sample ends the lane: recorded, nothing else of it counts.
    const M sing = on(hn::Le(type2, singular));
    if (HWY_UNLIKELY(!hn::AllFalse(d, sing))) {
      if (kAllLive) return k;
      s.failed = hn::IfThenElse(sing, ks, s.failed);
      s.first_type2 = hn::IfThenElse(sing, hn::Min(s.first_type2, ks), s.first_type2);
      s.next = hn::IfThenElse(sing, ks, s.next);
      s.live = hn::AndNot(sing, s.live);
      if (hn::AllFalse(d, s.live)) return k + 1;
    }

    // F = platform + legs 1, 2, 3, in that order.
    const Vec3& p = in.platform_force[k];
    const V Fx = hn::Add(kShared ? hn::Set(d, sh->force[0]) : hn::Add(hn::Add(hn::Set(d, p.x()), fa(4)), fb(4)), fc(4));
    const V Fy = hn::Add(kShared ? hn::Set(d, sh->force[1]) : hn::Add(hn::Add(hn::Set(d, p.y()), fa(5)), fb(5)), fc(5));
    const V Fz = hn::Add(kShared ? hn::Set(d, sh->force[2]) : hn::Add(hn::Add(hn::Set(d, p.z()), fa(6)), fb(6)), fc(6));
    const V inv_det = hn::Div(one, det);
    // r3 x r1 and r1 x r2.
    const V c2x = hn::Sub(hn::Mul(c1, a2), hn::Mul(c2, a1));
    const V c2y = hn::Sub(hn::Mul(c2, a0), hn::Mul(c0, a2));
    const V c2z = hn::Sub(hn::Mul(c0, a1), hn::Mul(c1, a0));
    const V c3x = kShared ? hn::Set(d, sh->c3[0]) : hn::Sub(hn::Mul(a1, b2), hn::Mul(a2, b1));
    const V c3y = kShared ? hn::Set(d, sh->c3[1]) : hn::Sub(hn::Mul(a2, b0), hn::Mul(a0, b2));
    const V c3z = kShared ? hn::Set(d, sh->c3[2]) : hn::Sub(hn::Mul(a0, b1), hn::Mul(a1, b0));
    V tau[3];
    tau[0] = hn::Mul(hn::Mul(ga(3), Dot3(c1x, c1y, c1z, Fx, Fy, Fz)), inv_det);
    tau[1] = hn::Mul(hn::Mul(gb(3), Dot3(c2x, c2y, c2z, Fx, Fy, Fz)), inv_det);
    tau[2] = hn::Mul(hn::Mul(fc(3), Dot3(c3x, c3y, c3z, Fx, Fy, Fz)), inv_det);

    // MetricsAccumulator::sample. std::min(min, type2) = type2 < min ? type2 : min = Min(type2, min),
    // neither being NaN. First samples: kNone until set, then min(first, k) keeps the first.
    s.min_type2 = keep(hn::Min(type2, s.min_type2), s.min_type2);
    const M below = on(hn::Lt(type2, min_type2_margin));
    s.first_type2 = hn::IfThenElse(below, hn::Min(s.first_type2, ks), s.first_type2);
    const M positive = hn::Gt(det, zero);
    M crossed = hn::FirstN(d, 0);
    if (k > 0) {
      crossed = on(hn::Xor(positive, s.last_positive));
      s.first_crossed = hn::IfThenElse(crossed, hn::Min(s.first_crossed, ks), s.first_crossed);
    }
    s.last_positive = kAllLive ? positive : hn::Or(hn::And(s.live, positive), hn::AndNot(s.live, s.last_positive));
    for (int i = 0; i < 3; ++i) {
      const V abs_tau = hn::Abs(tau[i]);
      s.sum_sq[i] = keep(hn::Add(s.sum_sq[i], hn::Mul(tau[i], tau[i])), s.sum_sq[i]);
      // std::max(peak_i, a) = peak_i < a ? a : peak_i = Max(a, peak_i) (x86: second operand
      // for NaN and for equal operands; Highway's scalar Max too; peak_i is never NaN).
      s.peak_motor[i] = keep(hn::Max(abs_tau, s.peak_motor[i]), s.peak_motor[i]);
      const M higher = on(hn::Gt(abs_tau, s.peak));
      s.peak = hn::IfThenElse(higher, abs_tau, s.peak);
      s.peak_sample = hn::IfThenElse(higher, ks, s.peak_sample);
      s.peak_motor_index = hn::IfThenElse(higher, hn::Set(d, static_cast<double>(i)), s.peak_motor_index);
    }
    // Some |tau_i| of this sample is above max_torque exactly when the running peak (over this
    // and the earlier samples, -1 before: max_torque >= 0 or NaN) is, so the first sample where
    // the peak is above it is the first where some |tau_i| is.
    const M over = on(hn::Gt(s.peak, max_torque));
    s.first_torque = hn::IfThenElse(over, hn::Min(s.first_torque, ks), s.first_torque);
    if (bounded) {
      // Some condition of infeasibility appeared at this sample (an earlier one would have
      // stopped the lane): it stops after it.
      const M flagged = hn::Or(below, hn::Or(crossed, over));
      const bool any = !hn::AllFalse(d, flagged);
      if (any) {
        s.next = hn::IfThenElse(flagged, hn::Set(d, static_cast<double>(k + 1)), s.next);
        s.live = hn::AndNot(flagged, s.live);
      }
      s.pruned = hn::IfThenElse(hn::And(s.live, hn::Gt(s.peak, s.bound)), one, s.pruned);
      if (any && (kAllLive || hn::AllFalse(d, s.live))) return k + 1;
    }
  }
  return k;
}

// One group of lanes [g, g + N) over samples [k_begin, k_end).
template <Kind K0, Kind K1, Kind K2, bool kSameStride, bool kShared>
HWY_NOINLINE void AdvanceGroup(const TileInput& in, TileState& st, const LegLoad (&L)[3], const SharedRow* shared,
                               std::size_t g, std::size_t k_begin, std::size_t k_end, bool bounded) {
  const D d;
  const V one = hn::Set(d, 1.0), zero = hn::Zero(d);
  Lanes s;
  s.live = hn::Gt(hn::Load(d, &st.active[g]), zero);
  if (hn::AllFalse(d, s.live)) return;
  for (int i = 0; i < 3; ++i) {
    s.sum_sq[i] = hn::Load(d, &st.sum_sq[i][g]);
    s.peak_motor[i] = hn::Load(d, &st.peak_motor[i][g]);
  }
  s.peak = hn::Load(d, &st.peak[g]);
  s.peak_sample = hn::Load(d, &st.peak_sample[g]);
  s.peak_motor_index = hn::Load(d, &st.peak_motor_index[g]);
  s.min_type2 = hn::Load(d, &st.min_type2[g]);
  s.first_type2 = hn::Load(d, &st.first_type2[g]);
  s.first_crossed = hn::Load(d, &st.first_crossed[g]);
  s.first_torque = hn::Load(d, &st.first_torque[g]);
  s.failed = hn::Load(d, &st.failed[g]);
  s.next = hn::Load(d, &st.next[g]);
  s.pruned = hn::Load(d, &st.pruned[g]);
  s.bound = hn::Load(d, &st.bound[g]);
  s.last_positive = hn::Gt(hn::Load(d, &st.last_positive[g]), zero);

  std::size_t k = k_begin;
  if (hn::AllTrue(d, s.live)) {
    k = Steps<K0, K1, K2, kSameStride, kShared, true>(in, L, shared, k_begin, s, k, k_end, bounded);
  }
  if (k < k_end && !hn::AllFalse(d, s.live)) {
    Steps<K0, K1, K2, kSameStride, kShared, false>(in, L, shared, k_begin, s, k, k_end, bounded);
  }

  s.next = hn::IfThenElse(s.live, hn::Set(d, static_cast<double>(k_end)), s.next);
  for (int i = 0; i < 3; ++i) {
    hn::Store(s.sum_sq[i], d, &st.sum_sq[i][g]);
    hn::Store(s.peak_motor[i], d, &st.peak_motor[i][g]);
  }
  hn::Store(s.peak, d, &st.peak[g]);
  hn::Store(s.peak_sample, d, &st.peak_sample[g]);
  hn::Store(s.peak_motor_index, d, &st.peak_motor_index[g]);
  hn::Store(s.min_type2, d, &st.min_type2[g]);
  hn::Store(s.first_type2, d, &st.first_type2[g]);
  hn::Store(s.first_crossed, d, &st.first_crossed[g]);
  hn::Store(s.first_torque, d, &st.first_torque[g]);
  hn::Store(s.failed, d, &st.failed[g]);
  hn::Store(s.next, d, &st.next[g]);
  hn::Store(s.pruned, d, &st.pruned[g]);
  hn::Store(hn::IfThenElseZero(s.last_positive, one), d, &st.last_positive[g]);
  hn::Store(hn::IfThenElseZero(s.live, one), d, &st.active[g]);
}

void AdvanceTile(const TileInput& in, TileState& st, std::size_t lanes, std::size_t k_begin, std::size_t k_end,
                 bool bounded) {
  const D d;
  const std::size_t N = hn::Lanes(d);
  const bool same_stride = in.stride[0] == in.stride[1] && in.stride[1] == in.stride[2];
  HWY_ALIGN SharedRow shared[kSharedSamples];
  for (std::size_t k0 = k_begin; k0 < k_end; k0 += kSharedSamples) {
    const std::size_t k1 = std::min(k_end, k0 + kSharedSamples);
    std::size_t shared_a = ~std::size_t{0}, shared_b = ~std::size_t{0};  // the legs `shared` holds
    for (std::size_t g = 0; g < lanes; g += N) {
      const LegLoad L[3] = {Classify(in, 0, g, N), Classify(in, 1, g, N), Classify(in, 2, g, N)};
      const Kind k0a = L[0].kind, k1a = L[1].kind, k2a = L[2].kind;
      if (k0a == Kind::same && k1a == Kind::same && k2a == Kind::run) {
        if (L[0].first != shared_a || L[1].first != shared_b) {
          FillShared(in, L, k0, k1, shared);
          shared_a = L[0].first;
          shared_b = L[1].first;
        }
        if (same_stride) {
          AdvanceGroup<Kind::same, Kind::same, Kind::run, true, true>(in, st, L, shared, g, k0, k1, bounded);
        } else {
          AdvanceGroup<Kind::same, Kind::same, Kind::run, false, true>(in, st, L, shared, g, k0, k1, bounded);
        }
      } else if (k0a == Kind::same && k1a == Kind::window && k2a == Kind::run) {
        if (same_stride) {
          AdvanceGroup<Kind::same, Kind::window, Kind::run, true, false>(in, st, L, nullptr, g, k0, k1, bounded);
        } else {
          AdvanceGroup<Kind::same, Kind::window, Kind::run, false, false>(in, st, L, nullptr, g, k0, k1, bounded);
        }
      } else if (k0a == Kind::window && k1a == Kind::window && k2a == Kind::run) {
        AdvanceGroup<Kind::window, Kind::window, Kind::run, false, false>(in, st, L, nullptr, g, k0, k1, bounded);
      } else if (k0a == Kind::run && k1a == Kind::same && k2a == Kind::same) {
        // Studies where only leg 1's offset varies, or only leg 2's (below).
        AdvanceGroup<Kind::run, Kind::same, Kind::same, false, false>(in, st, L, nullptr, g, k0, k1, bounded);
      } else if (k0a == Kind::same && k1a == Kind::run && k2a == Kind::same) {
        AdvanceGroup<Kind::same, Kind::run, Kind::same, false, false>(in, st, L, nullptr, g, k0, k1, bounded);
      } else if (k0a == Kind::window && k1a == Kind::run && k2a == Kind::same) {
        AdvanceGroup<Kind::window, Kind::run, Kind::same, false, false>(in, st, L, nullptr, g, k0, k1, bounded);
      } else {
        AdvanceGroup<Kind::any, Kind::any, Kind::any, false, false>(in, st, L, nullptr, g, k0, k1, bounded);
      }
    }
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
