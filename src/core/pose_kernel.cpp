// The per-pose SIMD kernel (pose_kernel.hpp), compiled once per Highway target (foreach_target)
// and dispatched at run time. Every line mirrors an expression of the scalar route, named in
// the comment above it, operation for operation: solve_leg and jacobians (kinematics.hxx),
// platform_joint_motion and leg_rates (kinematics.hpp/.hxx), leg_terms<false, true>
// (dynamics.hxx). Eigen evaluates a Vec2 expression per component in the order written, a Vec2
// dot product as x + y, and the norm of a row of a 3x3 matrix as x + (y + z); a scalar product
// chain such as `a * b * v` as (a b) v. std::clamp and std::max are written as the compares
// they are. No fused multiply-add: this file is compiled with -ffp-contract=off.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "core/pose_kernel.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "core/evaluate.hpp"
#include "core/pose_kernel.hpp"

HWY_BEFORE_NAMESPACE();
namespace pkmx::pose_kernel::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// One leg's constants and the pose, as vectors: in EvaluatePose the legs vary across lanes and
// the pose is broadcast, in EvaluatePoses the reverse.
template <class V>
struct LegIn {
  V ax, ay, cbx, cby, l1, l2, sigma, reach_max, reach_min;
  V m1, c1, crank_inertia, m2, c2, coupler_inertia, carriage_mass, ux, uy;
};
template <class V>
struct PoseIn {
  V x, y, c, sn, xd, yd, phid, xdd, ydd, phidd;
};
template <class V>
struct LegOut {
  V regular;  // 1 where the leg is regular (LegOutput::regular), else 0
  V bx, by, mx, my, utx, uty, uax, uay, sin_gap, nx, ny, jp_phi, j_theta, type2_phi, row_norm;
  V td, ad, tdd, add, fx, fy, f_phi, axis_load, along;
};

// The base's velocity and acceleration along its rail (v_A = sdot u, a_A = sddot u): the
// moving-axis route (kMoving), leg_rates with (v_B - v_A, a_B - a_A) and leg_terms<true, true>.
template <class V>
struct BaseMotion {
  V vx, vy, ax, ay;
};

template <bool kMoving, class D, class V = hn::Vec<D>>
HWY_INLINE LegOut<V> SolveLegImpl(D d, const LegIn<V>& leg, V leg_ax, V leg_ay, const PoseIn<V>& p, V gx, V gy,
                                  V inv_length, const BaseMotion<V>& base) {
  const V zero = hn::Zero(d), one = hn::Set(d, 1.0), minus_one = hn::Set(d, -1.0), two = hn::Set(d, 2.0);
  const V l1 = leg.l1, l2 = leg.l2;
  LegOut<V> o;
  // platform_joint_world: B = (x + (c cbx - s cby), y + (s cbx + c cby)).
  o.bx = hn::Add(p.x, hn::Sub(hn::Mul(p.c, leg.cbx), hn::Mul(p.sn, leg.cby)));
  o.by = hn::Add(p.y, hn::Add(hn::Mul(p.sn, leg.cbx), hn::Mul(p.c, leg.cby)));
  const V bx = o.bx, by = o.by;

  // solve_leg: d = B - A, dist = |d|, the reach test with its tolerance.
  const V dx = hn::Sub(bx, leg_ax), dy = hn::Sub(by, leg_ay);
  const V dist = hn::Sqrt(hn::Add(hn::Mul(dx, dx), hn::Mul(dy, dy)));
  const auto reach = hn::And(hn::Le(dist, leg.reach_max), hn::Ge(dist, leg.reach_min));
  // cos_delta = clamp((l1 l1 + dist dist - l2 l2) / (2 l1 dist), -1, 1).
  V cos_delta = hn::Div(hn::Sub(hn::Add(hn::Mul(l1, l1), hn::Mul(dist, dist)), hn::Mul(l2, l2)),
                        hn::Mul(hn::Mul(two, l1), dist));
  cos_delta = hn::IfThenElse(hn::Lt(cos_delta, minus_one), minus_one,
                             hn::IfThenElse(hn::Lt(one, cos_delta), one, cos_delta));
  // sin_delta = sqrt(max(0, 1 - cos_delta^2)).
  const V gap = hn::Sub(one, hn::Mul(cos_delta, cos_delta));
  const V sin_delta = hn::Sqrt(hn::IfThenElse(hn::Lt(zero, gap), gap, zero));
  const V ugx = hn::Div(dx, dist), ugy = hn::Div(dy, dist);
  // u_theta = cos_delta u_gamma - (sigma sin_delta) perp(u_gamma).
  const V ss = hn::Mul(leg.sigma, sin_delta);
  const V utx = hn::Sub(hn::Mul(cos_delta, ugx), hn::Mul(ss, hn::Neg(ugy)));
  const V uty = hn::Sub(hn::Mul(cos_delta, ugy), hn::Mul(ss, ugx));
  // M = A + l1 u_theta; n = B - M; u_alpha = n / |n|; sin_gap = u_theta x u_alpha.
  const V mx = hn::Add(leg_ax, hn::Mul(l1, utx)), my = hn::Add(leg_ay, hn::Mul(l1, uty));
  const V nx = hn::Sub(bx, mx), ny = hn::Sub(by, my);
  const V n_norm = hn::Sqrt(hn::Add(hn::Mul(nx, nx), hn::Mul(ny, ny)));
  const V uax = hn::Div(nx, n_norm), uay = hn::Div(ny, n_norm);
  const V sin_gap = hn::Sub(hn::Mul(utx, uay), hn::Mul(uty, uax));
  o.regular = hn::IfThenElseZero(hn::And(reach, hn::And(hn::Gt(dist, zero), hn::Gt(n_norm, zero))), one);
  o.mx = mx, o.my = my, o.utx = utx, o.uty = uty, o.uax = uax, o.uay = uay, o.sin_gap = sin_gap;
  o.nx = nx, o.ny = ny;

  // jacobians: arm r = B - C, e_r = perp(r); J_p row (n, n . e_r), J_theta = l1 n . perp(u_theta);
  // N row (u_alpha, (u_alpha . e_r) / L) and its norm.
  const V rx = hn::Sub(bx, p.x), ry = hn::Sub(by, p.y);
  const V erx = hn::Neg(ry), ery = rx;
  const V etx = hn::Neg(uty), ety = utx;  // e_theta = perp(u_theta)
  const V eax = hn::Neg(uay), eay = uax;  // e_alpha = perp(u_alpha)
  o.jp_phi = hn::Add(hn::Mul(nx, erx), hn::Mul(ny, ery));
  o.j_theta = hn::Mul(l1, hn::Add(hn::Mul(nx, etx), hn::Mul(ny, ety)));
  o.type2_phi = hn::Mul(hn::Add(hn::Mul(uax, erx), hn::Mul(uay, ery)), inv_length);
  o.row_norm = hn::Sqrt(hn::Add(hn::Mul(uax, uax), hn::Add(hn::Mul(uay, uay), hn::Mul(o.type2_phi, o.type2_phi))));

  // platform_joint_motion: v_B = (xd, yd) + phid e_r; a_B = (xdd, ydd) + phidd e_r - (phid phid) r.
  V vx = hn::Add(p.xd, hn::Mul(p.phid, erx)), vy = hn::Add(p.yd, hn::Mul(p.phid, ery));
  const V w2 = hn::Mul(p.phid, p.phid);
  V abx = hn::Sub(hn::Add(p.xdd, hn::Mul(p.phidd, erx)), hn::Mul(w2, rx));
  V aby = hn::Sub(hn::Add(p.ydd, hn::Mul(p.phidd, ery)), hn::Mul(w2, ry));
  if constexpr (kMoving) {
    // leg_rates(leg, s, v_B, a_B, v_A, a_A): the fixed-base rates of (v_B - v_A, a_B - a_A).
    vx = hn::Sub(vx, base.vx), vy = hn::Sub(vy, base.vy);
    abx = hn::Sub(abx, base.ax), aby = hn::Sub(aby, base.ay);
  }

  // leg_rates.
  const V inv_gap = hn::Div(one, sin_gap);
  const V td = hn::Div(hn::Mul(hn::Add(hn::Mul(vx, uax), hn::Mul(vy, uay)), inv_gap), l1);
  const V ad = hn::Div(hn::Mul(hn::Neg(hn::Add(hn::Mul(vx, utx), hn::Mul(vy, uty))), inv_gap), l2);
  const V k1 = hn::Mul(hn::Mul(l1, td), td), k2 = hn::Mul(hn::Mul(l2, ad), ad);
  const V hx = hn::Add(hn::Add(abx, hn::Mul(k1, utx)), hn::Mul(k2, uax));
  const V hy = hn::Add(hn::Add(aby, hn::Mul(k1, uty)), hn::Mul(k2, uay));
  const V tdd = hn::Div(hn::Mul(hn::Add(hn::Mul(hx, uax), hn::Mul(hy, uay)), inv_gap), l1);
  const V add = hn::Div(hn::Mul(hn::Neg(hn::Add(hn::Mul(hx, utx), hn::Mul(hy, uty))), inv_gap), l2);
  o.td = td, o.ad = ad, o.tdd = tdd, o.add = add;

  // leg_terms<false, true> (kMoving: <true, true>): generalised forces on theta and alpha, the force on B,
  // the axis load.
  const V m1 = leg.m1, c1 = leg.c1, m2 = leg.m2, c2 = leg.c2;
  const V g_dot = hn::Add(hn::Mul(gx, hn::Mul(c1, etx)), hn::Mul(gy, hn::Mul(c1, ety)));
  V q_theta = hn::Sub(hn::Mul(leg.crank_inertia, tdd), hn::Mul(m1, g_dot));
  const V td2 = hn::Mul(td, td), ad2 = hn::Mul(ad, ad);
  // Crank and coupler accelerations: tdd e_theta - td^2 u_theta, add e_alpha - ad^2 u_alpha.
  const V ctx = hn::Sub(hn::Mul(tdd, etx), hn::Mul(td2, utx)), cty = hn::Sub(hn::Mul(tdd, ety), hn::Mul(td2, uty));
  const V cax = hn::Sub(hn::Mul(add, eax), hn::Mul(ad2, uax)), cay = hn::Sub(hn::Mul(add, eay), hn::Mul(ad2, uay));
  V acx = hn::Add(hn::Mul(l1, ctx), hn::Mul(c2, cax)), acy = hn::Add(hn::Mul(l1, cty), hn::Mul(c2, cay));
  if constexpr (kMoving) {
    // The crank's centre of mass moves with A: q_theta += m1 (a_A . (c1 e_theta)); a_coupler += a_A.
    q_theta = hn::Add(q_theta, hn::Mul(m1, hn::Add(hn::Mul(base.ax, hn::Mul(c1, etx)), hn::Mul(base.ay, hn::Mul(c1, ety)))));
    acx = hn::Add(acx, base.ax), acy = hn::Add(acy, base.ay);
  }
  const V wx = hn::Mul(m2, hn::Sub(acx, gx)), wy = hn::Mul(m2, hn::Sub(acy, gy));
  q_theta = hn::Add(q_theta, hn::Add(hn::Mul(wx, hn::Mul(l1, etx)), hn::Mul(wy, hn::Mul(l1, ety))));
  const V q_alpha = hn::Add(hn::Add(hn::Mul(wx, hn::Mul(c2, eax)), hn::Mul(wy, hn::Mul(c2, eay))),
                            hn::Mul(leg.coupler_inertia, add));
  const V kt = hn::Mul(hn::Div(q_theta, l1), inv_gap), ka = hn::Mul(hn::Div(q_alpha, l2), inv_gap);
  o.fx = hn::Sub(hn::Mul(kt, uax), hn::Mul(ka, utx));
  o.fy = hn::Sub(hn::Mul(kt, uay), hn::Mul(ka, uty));
  o.f_phi = hn::Add(hn::Mul(o.fx, erx), hn::Mul(o.fy, ery));
  // q_A = (m1 (a_crank - g) + w) - m_carriage g; axis_load = (q_A - f) . u_i; along = n . u_i.
  const V mc = leg.carriage_mass;
  V qax = hn::Sub(hn::Add(hn::Mul(m1, hn::Sub(hn::Mul(c1, ctx), gx)), wx), hn::Mul(mc, gx));
  V qay = hn::Sub(hn::Add(hn::Mul(m1, hn::Sub(hn::Mul(c1, cty), gy)), wy), hn::Mul(mc, gy));
  if constexpr (kMoving) {
    // q_A += (m1 + m_carriage) a_A.
    const V m_base = hn::Add(m1, mc);
    qax = hn::Add(qax, hn::Mul(m_base, base.ax)), qay = hn::Add(qay, hn::Mul(m_base, base.ay));
  }
  o.axis_load = hn::Add(hn::Mul(hn::Sub(qax, o.fx), leg.ux), hn::Mul(hn::Sub(qay, o.fy), leg.uy));
  o.along = hn::Add(hn::Mul(nx, leg.ux), hn::Mul(ny, leg.uy));
  return o;
}

// The axes at rest: leg_rates(leg, s, v_B, a_B) and leg_terms<false, true>.
template <class D, class V = hn::Vec<D>>
HWY_INLINE LegOut<V> SolveLeg(D d, const LegIn<V>& leg, const PoseIn<V>& p, V gx, V gy, V inv_length) {
  return SolveLegImpl<false>(d, leg, leg.ax, leg.ay, p, gx, gy, inv_length,
                             BaseMotion<V>{leg.ax, leg.ay, leg.ax, leg.ay});
}

template <class D, class V = hn::Vec<D>>
HWY_INLINE void StoreLegs(D d, const LegOut<V>& o, LegOutput& out, std::size_t g) {
  hn::Store(o.regular, d, out.regular + g);
  hn::Store(o.bx, d, out.platform_x + g);
  hn::Store(o.by, d, out.platform_y + g);
  hn::Store(o.mx, d, out.elbow_x + g);
  hn::Store(o.my, d, out.elbow_y + g);
  hn::Store(o.utx, d, out.u_theta_x + g);
  hn::Store(o.uty, d, out.u_theta_y + g);
  hn::Store(o.uax, d, out.u_alpha_x + g);
  hn::Store(o.uay, d, out.u_alpha_y + g);
  hn::Store(o.sin_gap, d, out.sin_gap + g);
  hn::Store(o.nx, d, out.n_x + g);
  hn::Store(o.ny, d, out.n_y + g);
  hn::Store(o.jp_phi, d, out.jp_phi + g);
  hn::Store(o.j_theta, d, out.j_theta + g);
  hn::Store(o.type2_phi, d, out.type2_phi + g);
  hn::Store(o.row_norm, d, out.type2_row_norm + g);
  hn::Store(o.td, d, out.theta_dot + g);
  hn::Store(o.ad, d, out.alpha_dot + g);
  hn::Store(o.tdd, d, out.theta_ddot + g);
  hn::Store(o.add, d, out.alpha_ddot + g);
  hn::Store(o.fx, d, out.force_x + g);
  hn::Store(o.fy, d, out.force_y + g);
  hn::Store(o.f_phi, d, out.force_phi + g);
  hn::Store(o.axis_load, d, out.axis_load + g);
  hn::Store(o.along, d, out.along + g);
}

// Eigen's 3x3 determinant (bruteforce_det3_helper): rows (a, b, c),
// a0 (b1 c2 - b2 c1) - a1 (b0 c2 - b2 c0) + a2 (b0 c1 - b1 c0).
template <class V>
HWY_INLINE V Det3(V a0, V a1, V a2, V b0, V b1, V b2, V c0, V c1, V c2) {
  const V h0 = hn::Mul(a0, hn::Sub(hn::Mul(b1, c2), hn::Mul(b2, c1)));
  const V h1 = hn::Mul(a1, hn::Sub(hn::Mul(b0, c2), hn::Mul(b2, c0)));
  const V h2 = hn::Mul(a2, hn::Sub(hn::Mul(b0, c1), hn::Mul(b1, c0)));
  return hn::Add(hn::Sub(h0, h1), h2);
}

// (a0 b0 + a1 b1) + a2 b2: Eigen's order for a dot product of two Vec3.
template <class V>
HWY_INLINE V Dot3(V a0, V a1, V a2, V b0, V b1, V b2) {
  return hn::Add(hn::Add(hn::Mul(a0, b0), hn::Mul(a1, b1)), hn::Mul(a2, b2));
}

// std::min(a, b) = b < a ? b : a.
template <class V>
HWY_INLINE V StdMin(V a, V b) {
  return hn::IfThenElse(hn::Lt(b, a), b, a);
}

// Lanes g .. g + N - 1 of (v0, v1, v2, v2), built in registers (no store of the lanes read
// back as a vector, which the store buffer could not forward).
template <class D, class V = hn::Vec<D>>
HWY_INLINE V LegLanesOf(D d, std::size_t g, double v0, double v1, double v2) {
#if HWY_TARGET == HWY_SCALAR
  return hn::Set(d, g == 0 ? v0 : g == 1 ? v1 : v2);
#else
  constexpr std::size_t N = hn::MaxLanes(D());
  if constexpr (N >= 4) {
    return hn::ConcatUpperLower(d, hn::Set(d, v2), hn::InterleaveLower(d, hn::Set(d, v0), hn::Set(d, v1)));
  } else if constexpr (N == 2) {
    return g == 0 ? hn::InterleaveLower(d, hn::Set(d, v0), hn::Set(d, v1)) : hn::Set(d, v2);
  } else {
    return hn::Set(d, g == 0 ? v0 : g == 1 ? v1 : v2);
  }
#endif
}

// Lanes g .. g + N - 1 of the legs: from the packed design, or from the design itself.
template <class D, class V = hn::Vec<D>>
HWY_INLINE LegIn<V> LoadLegs(D d, std::size_t g, const Design& design, const LegLanes* packed,
                             const double* sigma) {
  if (packed) {
    const LegLanes& legs = *packed;
    const auto load = [&](const double* lanes) { return hn::Load(d, lanes + g); };
    return {load(legs.base_x),        load(legs.base_y),      load(legs.cb_x),
            load(legs.cb_y),          load(legs.l1),          load(legs.l2),
            load(sigma),              load(legs.reach_max),   load(legs.reach_min),
            load(legs.crank_mass),    load(legs.crank_c1),    load(legs.crank_inertia),
            load(legs.coupler_mass),  load(legs.coupler_c2),  load(legs.coupler_inertia),
            load(legs.carriage_mass), load(legs.rail_x),      load(legs.rail_y)};
  }
  const LegConstants c0 = leg_constants(design.legs[0]);
  const LegConstants c1 = leg_constants(design.legs[1]);
  const LegConstants c2 = leg_constants(design.legs[2]);
  const auto lanes = [&](double LegConstants::*field) { return LegLanesOf(d, g, c0.*field, c1.*field, c2.*field); };
  return {lanes(&LegConstants::base_x),        lanes(&LegConstants::base_y),
          lanes(&LegConstants::cb_x),          lanes(&LegConstants::cb_y),
          lanes(&LegConstants::l1),            lanes(&LegConstants::l2),
          hn::Load(d, sigma + g),              lanes(&LegConstants::reach_max),
          lanes(&LegConstants::reach_min),     lanes(&LegConstants::crank_mass),
          lanes(&LegConstants::crank_c1),      lanes(&LegConstants::crank_inertia),
          lanes(&LegConstants::coupler_mass),  lanes(&LegConstants::coupler_c2),
          lanes(&LegConstants::coupler_inertia), lanes(&LegConstants::carriage_mass),
          lanes(&LegConstants::rail_x),        lanes(&LegConstants::rail_y)};
}

#if HWY_TARGET != HWY_SCALAR
// The Leg as 18 consecutive doubles (standard layout): its raw fields by index.
namespace leg_layout {
constexpr std::size_t at(std::size_t byte_offset) { return byte_offset / sizeof(double); }
constexpr std::size_t kBase0 = at(offsetof(Leg, base0)), kRail = at(offsetof(Leg, rail)),
                      kOffset = at(offsetof(Leg, offset)), kL1 = at(offsetof(Leg, crank_length)),
                      kL2 = at(offsetof(Leg, coupler_length)), kCb = at(offsetof(Leg, platform_joint)),
                      kCrank = at(offsetof(Leg, crank)), kCoupler = at(offsetof(Leg, coupler)),
                      kRotor = at(offsetof(Leg, rotor_inertia)), kCarriage = at(offsetof(Leg, carriage_mass));
static_assert(std::is_standard_layout_v<Leg> && sizeof(Leg) == 18 * sizeof(double));
static_assert(kBase0 == 0 && kRail == 2 && kOffset == 4 && kL1 == 6 && kL2 == 7 && kCb == 8 && kCrank == 10 &&
                  kCoupler == 13 && kRotor == 16 && kCarriage == 17,
              "LoadLegsTransposed reads the Leg in chunks of four doubles: update it with the Leg");
static_assert(offsetof(LinkInertia, mass) == 0 && offsetof(LinkInertia, com) == 8 &&
              offsetof(LinkInertia, inertia) == 16);
static_assert(offsetof(Design, legs) == 0 && sizeof(Design::legs) == 3 * sizeof(Leg));
}  // namespace leg_layout

// Four-lane targets, the design not packed: each leg's fields read as rows of four doubles and
// transposed in registers (the legs in lanes, lane 3 = leg 2), then leg_constants' expressions
// in lanes (the same operations, so the same bits as pack_legs): fewer operations than
// building each lane from scalars, and no store read back.
template <class D, class V = hn::Vec<D>>
HWY_INLINE LegIn<V> LoadLegsTransposed(D d, const Design& design, const double* sigma) {
  const double* leg0 = reinterpret_cast<const double*>(&design.legs[0]);
  constexpr std::size_t kStride = sizeof(Leg) / sizeof(double);
  constexpr std::size_t kChunk[5] = {0, 4, 8, 12, 14};
  V cols[5][4];  // cols[c][j]: field kChunk[c] + j
  for (std::size_t c = 0; c < 5; ++c) {
    const V r0 = hn::LoadU(d, leg0 + kChunk[c]);
    const V r1 = hn::LoadU(d, leg0 + kStride + kChunk[c]);
    const V r2 = hn::LoadU(d, leg0 + 2 * kStride + kChunk[c]);
    const V t0 = hn::InterleaveLower(d, r0, r1), t1 = hn::InterleaveUpper(d, r0, r1);  // r0[0] r1[0] r0[2] r1[2]
    const V t2 = hn::InterleaveLower(d, r2, r2), t3 = hn::InterleaveUpper(d, r2, r2);
    cols[c][0] = hn::ConcatLowerLower(d, t2, t0);
    cols[c][1] = hn::ConcatLowerLower(d, t3, t1);
    cols[c][2] = hn::ConcatUpperUpper(d, t2, t0);
    cols[c][3] = hn::ConcatUpperUpper(d, t3, t1);
  }
  const auto field = [&](std::size_t k) { return k >= 16 ? cols[4][k - 14] : cols[k / 4][k % 4]; };
  using namespace leg_layout;
  const V l1 = field(kL1), l2 = field(kL2), offset = field(kOffset);
  // leg.base() = base0 + offset rail; r_max = l1 + l2, tol = (4 eps) r_max.
  const V ax = hn::Add(field(kBase0), hn::Mul(offset, field(kRail)));
  const V ay = hn::Add(field(kBase0 + 1), hn::Mul(offset, field(kRail + 1)));
  const V r_max = hn::Add(l1, l2);
  const V tol = hn::Mul(hn::Set(d, 4.0 * std::numeric_limits<double>::epsilon()), r_max);
  // crank_inertia_about_base: (inertia + (mass r) r) + rotor, r = com l1.
  const V crank_mass = field(kCrank), r = hn::Mul(field(kCrank + 1), l1);
  const V crank_inertia = hn::Add(hn::Add(field(kCrank + 2), hn::Mul(hn::Mul(crank_mass, r), r)), field(kRotor));
  return {ax,
          ay,
          field(kCb),
          field(kCb + 1),
          l1,
          l2,
          hn::Load(d, sigma),
          hn::Add(r_max, tol),
          hn::Sub(hn::Abs(hn::Sub(l1, l2)), tol),
          crank_mass,
          r,
          crank_inertia,
          field(kCoupler),
          hn::Mul(field(kCoupler + 1), l2),
          field(kCoupler + 2),
          field(kCarriage),
          field(kRail),
          field(kRail + 1)};
}

// Legs 0, 1, 2 of four lanes: the lane of leg i + 1 and of leg i + 2 (mod 3) in lane i.
template <class D, class V = hn::Vec<D>>
HWY_INLINE V NextLeg(D d, V v) {
  alignas(32) static constexpr std::int64_t kNext[4] = {1, 2, 0, 3};
  return hn::TableLookupLanes(v, hn::SetTableIndices(d, kNext));
}
template <class D, class V = hn::Vec<D>>
HWY_INLINE V LegAfterNext(D d, V v) {
  alignas(32) static constexpr std::int64_t kAfterNext[4] = {2, 0, 1, 3};
  return hn::TableLookupLanes(v, hn::SetTableIndices(d, kAfterNext));
}

// The three legs' lanes as doubles.
template <class D, class V = hn::Vec<D>>
HWY_INLINE void LegValues(D /* d */, V v, double& v0, double& v1, double& v2) {
  const hn::Half<D> dh;
  const hn::Half<decltype(dh)> dq;
  const auto lo = hn::LowerHalf(dh, v);
  v0 = hn::GetLane(lo);
  v1 = hn::GetLane(hn::UpperHalf(dq, lo));
  v2 = hn::GetLane(hn::UpperHalf(dh, v));
}

// Vec3 p = lanes 0..2 of v.
template <class D, class V = hn::Vec<D>>
HWY_INLINE void StoreLegs3(D /* d */, V v, double* p) {
  const hn::Half<D> dh;
  hn::StoreU(hn::LowerHalf(dh, v), dh, p);
  p[2] = hn::GetLane(hn::UpperHalf(dh, v));
}

// Vec2 of leg i = (lane i of x, lane i of y), i = 0, 1, 2.
template <class D, class V = hn::Vec<D>>
HWY_INLINE void StoreLegs2(D d, V x, V y, double* p0, double* p1, double* p2) {
  const hn::Half<D> dh;
  const V lo = hn::InterleaveLower(d, x, y);  // x0 y0 x2 y2
  const V hi = hn::InterleaveUpper(d, x, y);  // x1 y1 x3 y3
  hn::StoreU(hn::LowerHalf(dh, lo), dh, p0);
  hn::StoreU(hn::LowerHalf(dh, hi), dh, p1);
  hn::StoreU(hn::UpperHalf(dh, lo), dh, p2);
}
#endif

PoseEvaluation EvaluatePose(const Design& design, const LegLanes* packed, const PoseInput& in, double cos_phi,
                            double sin_phi) {
  const hn::CappedTag<double, kLanes> d;
  using V = hn::Vec<decltype(d)>;
  const Pose& pose = *in.pose;
  const Vec3 &pdot = *in.pdot, &pddot = *in.pddot;
  const PoseIn<V> p{hn::Set(d, pose.x()),  hn::Set(d, pose.y()),  hn::Set(d, cos_phi),    hn::Set(d, sin_phi),
                    hn::Set(d, pdot.x()),  hn::Set(d, pdot.y()),  hn::Set(d, pdot.z()),  hn::Set(d, pddot.x()),
                    hn::Set(d, pddot.y()), hn::Set(d, pddot.z())};
  const V gx = hn::Set(d, design.gravity.x()), gy = hn::Set(d, design.gravity.y());
  const V inv_length = hn::Set(d, 1.0 / design.characteristic_length);
  // One object returned on every path (named return value, built in the caller's place); as
  // constructed (ik.reachable false) where a leg is not regular.
  PoseEvaluation ev;
#if HWY_TARGET != HWY_SCALAR
  if constexpr (hn::MaxLanes(decltype(d)()) >= 4) {
    // The three legs in one vector; then evaluate_pose_scalar's steps after the legs in lanes.
    const LegIn<V> leg = packed ? LoadLegs(d, 0, design, packed, in.sigma) : LoadLegsTransposed(d, design, in.sigma);
    const LegOut<V> o = SolveLeg(d, leg, p, gx, gy, inv_length);
    // Out of reach, or a leg on its base or folded onto B (lane 3 is leg 2 again): the caller
    // takes the scalar route.
    if (!hn::AllTrue(d, hn::Eq(o.regular, hn::Set(d, 1.0)))) return ev;
    double sin_gap[3], row_norm[3];
    LegValues(d, o.sin_gap, sin_gap[0], sin_gap[1], sin_gap[2]);
    LegValues(d, o.row_norm, row_norm[0], row_norm[1], row_norm[2]);
    // jacobians: type1 = min_i |sin_gap_i| from 1; det J_p; type2 = min(1, |det N| / prod |N_i|),
    // the product from 1 (1 * |N_0| = |N_0|).
    const double type1 =
        std::min(std::min(std::min(1.0, std::abs(sin_gap[0])), std::abs(sin_gap[1])), std::abs(sin_gap[2]));
    const double row_norms = (row_norm[0] * row_norm[1]) * row_norm[2];
    const V nx = o.nx, ny = o.ny, nz = o.jp_phi;
    const V nx1 = NextLeg(d, nx), ny1 = NextLeg(d, ny), nz1 = NextLeg(d, nz);
    const V nx2 = LegAfterNext(d, nx), ny2 = LegAfterNext(d, ny), nz2 = LegAfterNext(d, nz);
    // Lane 0 of Det3 with the legs as rows (the next leg's values in b, the one after in c).
    const double det_Jp = hn::GetLane(Det3(nx, ny, nz, nx1, ny1, nz1, nx2, ny2, nz2));
    const V ux = o.uax, uy = o.uay, uz = o.type2_phi;
    const V det_N = Det3(ux, uy, uz, NextLeg(d, ux), NextLeg(d, uy), NextLeg(d, uz), LegAfterNext(d, ux),
                         LegAfterNext(d, uy), LegAfterNext(d, uz));
    const double type2 = std::min(1.0, std::abs(hn::GetLane(det_N)) / row_norms);

    ev.ik.reachable = true;
    LegSolution* s = ev.ik.legs.data();
    for (std::size_t i = 0; i < 3; ++i) s[i].reachable = true, s[i].sin_gap = sin_gap[i];
    StoreLegs2(d, leg.ax, leg.ay, s[0].base_A.data(), s[1].base_A.data(), s[2].base_A.data());
    StoreLegs2(d, o.bx, o.by, s[0].platform_B.data(), s[1].platform_B.data(), s[2].platform_B.data());
    StoreLegs2(d, o.mx, o.my, s[0].elbow_M.data(), s[1].elbow_M.data(), s[2].elbow_M.data());
    StoreLegs2(d, o.utx, o.uty, s[0].u_theta.data(), s[1].u_theta.data(), s[2].u_theta.data());
    StoreLegs2(d, o.uax, o.uay, s[0].u_alpha.data(), s[1].u_alpha.data(), s[2].u_alpha.data());
    // J_p, column-major: column j holds component j of the three rows.
    StoreLegs3(d, nx, ev.jac.J_p.data());
    StoreLegs3(d, ny, ev.jac.J_p.data() + 3);
    StoreLegs3(d, nz, ev.jac.J_p.data() + 6);
    StoreLegs3(d, o.j_theta, ev.jac.J_theta.data());
    ev.jac.det_Jp = det_Jp;
    ev.jac.type1_margin = type1;
    ev.jac.type2_margin = type2;
    if (type1 <= kSingularMargin) {
      ev.status = PoseStatus::type1_singular;
      return ev;
    }
    if (type2 <= kSingularMargin) {
      ev.status = PoseStatus::type2_singular;
      return ev;
    }
    ev.status = PoseStatus::ok;
    StoreLegs3(d, o.td, ev.rates.theta_dot.data());
    StoreLegs3(d, o.ad, ev.rates.alpha_dot.data());
    StoreLegs3(d, o.tdd, ev.rates.theta_ddot.data());
    StoreLegs3(d, o.add, ev.rates.alpha_ddot.data());
    // F = platform_task_force + F_1 + F_2 + F_3, in that order.
    double fx[3], fy[3], fz[3];
    LegValues(d, o.fx, fx[0], fx[1], fx[2]);
    LegValues(d, o.fy, fy[0], fy[1], fy[2]);
    LegValues(d, o.f_phi, fz[0], fz[1], fz[2]);
    const double m = design.platform.mass;
    const double F0 = ((m * (pddot.x() - design.gravity.x()) + fx[0]) + fx[1]) + fx[2];
    const double F1 = ((m * (pddot.y() - design.gravity.y()) + fy[0]) + fy[1]) + fy[2];
    const double F2 = ((design.platform.inertia * pddot.z() + fz[0]) + fz[1]) + fz[2];
    // cofactor_solve, lane i for row i: c_i = r_(i+1) x r_(i+2) (c_0 = r2 x r3, c_1 = r3 x r1,
    // c_2 = r1 x r2), det = r_0 . c_0, cf_i = c_i . F; tau_i = (J_theta_i cf_i) inv_det,
    // force_i = load_i + (cf_i inv_det) along_i; tau and force stay 0 where det = 0.
    const V cx = hn::Sub(hn::Mul(ny1, nz2), hn::Mul(nz1, ny2));
    const V cy = hn::Sub(hn::Mul(nz1, nx2), hn::Mul(nx1, nz2));
    const V cz = hn::Sub(hn::Mul(nx1, ny2), hn::Mul(ny1, nx2));
    const double det = hn::GetLane(Dot3(nx, ny, nz, cx, cy, cz));
    if (!(std::abs(det) > 0.0)) return ev;
    const V inv_det = hn::Set(d, 1.0 / det);
    const V cf = Dot3(cx, cy, cz, hn::Set(d, F0), hn::Set(d, F1), hn::Set(d, F2));
    StoreLegs3(d, hn::Mul(hn::Mul(o.j_theta, cf), inv_det), ev.tau.data());
    StoreLegs3(d, hn::Add(o.axis_load, hn::Mul(hn::Mul(cf, inv_det), o.along)), ev.force.data());
    return ev;
  }
#endif
  // Fewer than four lanes: the legs in groups, the rest in plain doubles.
  const std::size_t N = hn::Lanes(d);
  LegOutput out;
  for (std::size_t g = 0; g < 3; g += N) {
    StoreLegs(d, SolveLeg(d, LoadLegs(d, g, design, packed, in.sigma), p, gx, gy, inv_length), out, g);
  }
  if (out.regular[0] == 0.0 || out.regular[1] == 0.0 || out.regular[2] == 0.0) return ev;
  assemble(design, pddot, out, ev);
  return ev;
}

// Leg i of the poses in lanes g .. g + N - 1 of a block; with the axes (kMoving), its base
// A_i = base0_i + s_i u_i per pose, and its crank rate and u(theta) stored at once.
template <bool kMoving, class D, class V = hn::Vec<D>>
HWY_INLINE LegOut<V> SolvePoseLeg(D d, const LegLanes& legs, const LegIn<V>& leg, std::size_t i, const PoseIn<V>& p,
                                  V gx, V gy, V inv_length, const AxisBlock* axes, MovingSummary* moving,
                                  std::size_t g) {
  if constexpr (kMoving) {
    // Leg::base() = base0 + offset rail with offset = s; v_A = sdot rail, a_A = sddot rail.
    const V s = hn::Load(d, axes->s[i] + g), s_dot = hn::Load(d, axes->s_dot[i] + g);
    const V s_ddot = hn::Load(d, axes->s_ddot[i] + g);
    const V ax = hn::Add(hn::Set(d, legs.base0_x[i]), hn::Mul(s, leg.ux));
    const V ay = hn::Add(hn::Set(d, legs.base0_y[i]), hn::Mul(s, leg.uy));
    const BaseMotion<V> base{hn::Mul(s_dot, leg.ux), hn::Mul(s_dot, leg.uy), hn::Mul(s_ddot, leg.ux),
                             hn::Mul(s_ddot, leg.uy)};
    LegOut<V> o = SolveLegImpl<true>(d, leg, ax, ay, p, gx, gy, inv_length, base);
    hn::Store(o.td, d, moving->theta_dot[i] + g);
    hn::Store(o.utx, d, moving->u_theta_x[i] + g);
    hn::Store(o.uty, d, moving->u_theta_y[i] + g);
    return o;
  } else {
    (void)legs, (void)i, (void)axes, (void)moving, (void)g;
    return SolveLeg(d, leg, p, gx, gy, inv_length);
  }
}

// evaluate_poses, and with axes (kMoving) evaluate_moving_poses: the bases A_i = base0_i + s_i u_i
// per pose, their rates, and the axis forces, crank rates and u(theta) of every pose.
template <bool kMoving>
HWY_INLINE void EvaluatePosesImpl(const LegLanes& legs, const double* sigma, const PoseBlock& in,
                                  const AxisBlock* axes, PoseSummary& out, MovingSummary* moving) {
  const hn::ScalableTag<double> d;
  using V = hn::Vec<decltype(d)>;
  const std::size_t N = hn::Lanes(d);
  const V zero = hn::Zero(d), one = hn::Set(d, 1.0);
  const V gx = hn::Set(d, legs.gravity_x), gy = hn::Set(d, legs.gravity_y);
  const V inv_length = hn::Set(d, legs.inv_length);
  LegIn<V> leg[3];
  for (std::size_t i = 0; i < 3; ++i) {
    leg[i] = {hn::Set(d, legs.base_x[i]),        hn::Set(d, legs.base_y[i]),       hn::Set(d, legs.cb_x[i]),
              hn::Set(d, legs.cb_y[i]),          hn::Set(d, legs.l1[i]),           hn::Set(d, legs.l2[i]),
              hn::Set(d, sigma[i]),              hn::Set(d, legs.reach_max[i]),    hn::Set(d, legs.reach_min[i]),
              hn::Set(d, legs.crank_mass[i]),    hn::Set(d, legs.crank_c1[i]),     hn::Set(d, legs.crank_inertia[i]),
              hn::Set(d, legs.coupler_mass[i]),  hn::Set(d, legs.coupler_c2[i]),   hn::Set(d, legs.coupler_inertia[i]),
              hn::Set(d, legs.carriage_mass[i]), hn::Set(d, legs.rail_x[i]),       hn::Set(d, legs.rail_y[i])};
  }
  const V platform_mass = hn::Set(d, legs.platform_mass), platform_inertia = hn::Set(d, legs.platform_inertia);
  for (std::size_t g = 0; g < in.count; g += N) {
    const auto load = [&](const double* lanes) { return hn::Load(d, lanes + g); };
    const PoseIn<V> p{load(in.x),  load(in.y),  load(in.cos_phi), load(in.sin_phi), load(in.xd),
                      load(in.yd), load(in.phid), load(in.xdd),   load(in.ydd),     load(in.phidd)};
    // The legs one after the other (named, not in an array: each one's vectors stay values the
    // compiler can keep in registers or drop, no copy of the whole LegOut), and what the pose
    // only stores, multiplies, takes the minimum of or sums in leg order (regular, crank rates,
    // type1, the row norms' product, F) folded in as soon as the leg is solved, in the scalar
    // route's order, so that fewer vectors stay live across the next legs.
    // jacobians: type1 = min_i |sin_gap_i| from 1; type2 = min(1, |det N| / prod |N_i|), the
    // product (|N_1| |N_2|) |N_3|. F = platform_task_force + F_1 + F_2 + F_3.
    V fx = hn::Mul(platform_mass, hn::Sub(p.xdd, gx));
    V fy = hn::Mul(platform_mass, hn::Sub(p.ydd, gy));
    V fz = hn::Mul(platform_inertia, p.phidd);
    const LegOut<V> a = SolvePoseLeg<kMoving>(d, legs, leg[0], 0, p, gx, gy, inv_length, axes, moving, g);
    V regular = a.regular, type1 = StdMin(one, hn::Abs(a.sin_gap)), row_norms = a.row_norm;
    fx = hn::Add(fx, a.fx), fy = hn::Add(fy, a.fy), fz = hn::Add(fz, a.f_phi);
    const LegOut<V> b = SolvePoseLeg<kMoving>(d, legs, leg[1], 1, p, gx, gy, inv_length, axes, moving, g);
    regular = hn::Mul(regular, b.regular), type1 = StdMin(type1, hn::Abs(b.sin_gap));
    row_norms = hn::Mul(row_norms, b.row_norm);
    fx = hn::Add(fx, b.fx), fy = hn::Add(fy, b.fy), fz = hn::Add(fz, b.f_phi);
    const LegOut<V> c = SolvePoseLeg<kMoving>(d, legs, leg[2], 2, p, gx, gy, inv_length, axes, moving, g);
    regular = hn::Mul(regular, c.regular), type1 = StdMin(type1, hn::Abs(c.sin_gap));
    row_norms = hn::Mul(row_norms, c.row_norm);
    fx = hn::Add(fx, c.fx), fy = hn::Add(fy, c.fy), fz = hn::Add(fz, c.f_phi);
    hn::Store(regular, d, out.regular + g);
    hn::Store(type1, d, out.type1_margin + g);
    // det J_p; det N.
    hn::Store(Det3(a.nx, a.ny, a.jp_phi, b.nx, b.ny, b.jp_phi, c.nx, c.ny, c.jp_phi), d, out.det_Jp + g);
    const V det_N = Det3(a.uax, a.uay, a.type2_phi, b.uax, b.uay, b.type2_phi, c.uax, c.uay, c.type2_phi);
    hn::Store(StdMin(one, hn::Div(hn::Abs(det_N), row_norms)), d, out.type2_margin + g);
    // cofactor_solve with rows r1 = a, r2 = b, r3 = c: c1 = r2 x r3, det = r1 . c1,
    // cf = (c1 . F, (r3 x r1) . F, (r1 x r2) . F); tau_i = (J_theta_i cf_i) / det as
    // (J_theta_i cf_i) inv_det, force_i = load_i + (cf_i inv_det) along_i (torques_and_axis_forces);
    // tau and force stay 0 where det = 0.
    const V c1x = hn::Sub(hn::Mul(b.ny, c.jp_phi), hn::Mul(b.jp_phi, c.ny));
    const V c1y = hn::Sub(hn::Mul(b.jp_phi, c.nx), hn::Mul(b.nx, c.jp_phi));
    const V c1z = hn::Sub(hn::Mul(b.nx, c.ny), hn::Mul(b.ny, c.nx));
    const V c2x = hn::Sub(hn::Mul(c.ny, a.jp_phi), hn::Mul(c.jp_phi, a.ny));
    const V c2y = hn::Sub(hn::Mul(c.jp_phi, a.nx), hn::Mul(c.nx, a.jp_phi));
    const V c2z = hn::Sub(hn::Mul(c.nx, a.ny), hn::Mul(c.ny, a.nx));
    const V c3x = hn::Sub(hn::Mul(a.ny, b.jp_phi), hn::Mul(a.jp_phi, b.ny));
    const V c3y = hn::Sub(hn::Mul(a.jp_phi, b.nx), hn::Mul(a.nx, b.jp_phi));
    const V c3z = hn::Sub(hn::Mul(a.nx, b.ny), hn::Mul(a.ny, b.nx));
    const V det = Dot3(a.nx, a.ny, a.jp_phi, c1x, c1y, c1z);
    const auto solvable = hn::Gt(hn::Abs(det), zero);
    const V inv_det = hn::Div(one, det);
    const V cf0 = Dot3(c1x, c1y, c1z, fx, fy, fz);
    const V cf1 = Dot3(c2x, c2y, c2z, fx, fy, fz);
    const V cf2 = Dot3(c3x, c3y, c3z, fx, fy, fz);
    hn::Store(hn::IfThenElseZero(solvable, hn::Mul(hn::Mul(a.j_theta, cf0), inv_det)), d, out.tau0 + g);
    hn::Store(hn::IfThenElseZero(solvable, hn::Mul(hn::Mul(b.j_theta, cf1), inv_det)), d, out.tau1 + g);
    hn::Store(hn::IfThenElseZero(solvable, hn::Mul(hn::Mul(c.j_theta, cf2), inv_det)), d, out.tau2 + g);
    if constexpr (kMoving) {
      const auto force = [&](const LegOut<V>& o, V cf) {
        return hn::IfThenElseZero(solvable, hn::Add(o.axis_load, hn::Mul(hn::Mul(cf, inv_det), o.along)));
      };
      hn::Store(force(a, cf0), d, moving->force[0] + g);
      hn::Store(force(b, cf1), d, moving->force[1] + g);
      hn::Store(force(c, cf2), d, moving->force[2] + g);
    }
  }
}

void EvaluatePoses(const LegLanes& legs, const double* sigma, const PoseBlock& in, PoseSummary& out) {
  EvaluatePosesImpl<false>(legs, sigma, in, nullptr, out, nullptr);
}

void EvaluateMovingPoses(const LegLanes& legs, const double* sigma, const PoseBlock& in, const AxisBlock& axes,
                         PoseSummary& out, MovingSummary& moving) {
  EvaluatePosesImpl<true>(legs, sigma, in, &axes, out, &moving);
}

void PathSums(const double* w, std::size_t stride, std::size_t k, int lo, int hi, const double* values,
              const double* ref, std::size_t count, double* acc0, double* acc1, double* acc2) {
  const hn::ScalableTag<double> d;
  using V = hn::Vec<decltype(d)>;
  const std::size_t N = hn::Lanes(d);
  for (std::size_t g = 0; g < count; g += N) {
    const V r = hn::LoadU(d, ref + g);
    V a0 = hn::Zero(d), a1 = hn::Zero(d), a2 = hn::Zero(d);
    for (int q = lo; q < hi; ++q) {
      const auto uq = static_cast<std::size_t>(q);
      // AxisPathTable::at: v = values[q] - ref, sum += w v, in increasing q.
      const V v = hn::Sub(hn::Set(d, values[uq]), r);
      a0 = hn::Add(a0, hn::Mul(hn::LoadU(d, w + uq * stride + g), v));
      a1 = hn::Add(a1, hn::Mul(hn::LoadU(d, w + (k + uq) * stride + g), v));
      a2 = hn::Add(a2, hn::Mul(hn::LoadU(d, w + (2 * k + uq) * stride + g), v));
    }
    hn::StoreU(a0, d, acc0 + g);
    hn::StoreU(a1, d, acc1 + g);
    hn::StoreU(a2, d, acc2 + g);
  }
}

const char* TargetName() { return hwy::TargetName(HWY_TARGET); }

}  // namespace pkmx::pose_kernel::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pkmx::pose_kernel {

HWY_EXPORT(EvaluatePose);
HWY_EXPORT(EvaluatePoses);
HWY_EXPORT(EvaluateMovingPoses);
HWY_EXPORT(PathSums);
HWY_EXPORT(TargetName);

PoseEvaluation evaluate_pose(const Design& design, const LegLanes* packed, const PoseInput& in, double cos_phi,
                             double sin_phi) {
  return HWY_DYNAMIC_DISPATCH(EvaluatePose)(design, packed, in, cos_phi, sin_phi);
}

void evaluate_poses(const LegLanes& legs, const double* sigma, const PoseBlock& in, PoseSummary& out) {
  HWY_DYNAMIC_DISPATCH(EvaluatePoses)(legs, sigma, in, out);
}

void evaluate_moving_poses(const LegLanes& legs, const double* sigma, const PoseBlock& in, const AxisBlock& axes,
                           PoseSummary& out, MovingSummary& moving) {
  HWY_DYNAMIC_DISPATCH(EvaluateMovingPoses)(legs, sigma, in, axes, out, moving);
}

void path_sums(const double* w, std::size_t stride, std::size_t k, int lo, int hi, const double* values,
               const double* ref, std::size_t count, double* acc0, double* acc1, double* acc2) {
  HWY_DYNAMIC_DISPATCH(PathSums)(w, stride, k, lo, hi, values, ref, count, acc0, acc1, acc2);
}

const char* dispatch_target_name() { return HWY_DYNAMIC_DISPATCH(TargetName)(); }

}  // namespace pkmx::pose_kernel
#endif
