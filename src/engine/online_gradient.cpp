// The per-sample partials of the moving-axis evaluation (online_gradient.hpp), compiled once per
// Highway target (foreach_target). One template, sample_core, holds the model: instantiated on
// double it is sample_sensitivity (one sample, the static target), on lanes it is
// sample_sensitivities (a sample per lane, dispatched at run time). The lanes take the same
// operations in the same order as the scalar instance (IEEE add, subtract, multiply, divide and
// square root, compares and selects), so both give the same bits; no fused multiply-add (this
// file is compiled with -ffp-contract=off).
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "engine/online_gradient.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <stdexcept>
#include <type_traits>

#include "core/evaluate.hpp"
#include "engine/online_gradient.hpp"

#ifndef PKMX_ONLINE_GRADIENT_ONCE
#define PKMX_ONLINE_GRADIENT_ONCE
namespace pkmx::sensitivity {

// One sample's inputs as a flat array (the lanes take them field by field): per leg i at 8 i:
// B (x, y), v_B, a_B, the arm B - C; the platform's acceleration at 24; then per axis i at
// 27 + 3 i: s, sdot, sddot. The first 27 are SensitivityPath's fields.
inline constexpr int kInFields = 36;
inline constexpr int kInPddot = 24;
inline constexpr int kInAxes = SensitivityPath::kFields;
// One sample's results as a flat array, in SensitivityTable's field order.
using Table = SensitivityTable;
inline constexpr int kTau = Table::kTau, kForce = Table::kForce, kThetaDot = Table::kThetaDot, kSinGap = Table::kSinGap;
inline constexpr int kType2 = Table::kType2, kDet = Table::kDet, kDtau = Table::kDtau, kDforce = Table::kDforce;
inline constexpr int kDthetaDot = Table::kDthetaDot, kDsinGap = Table::kDsinGap, kDtype2 = Table::kDtype2;
inline constexpr int kOutFields = Table::kFields;

/// The platform's fields of one sample, as every route computes them (kinematics.hpp). Not
/// inlined: SensitivityPath (for the lanes) and the one-sample route run the same machine code.
/// GCC's SLP vectoriser can turn platform_joint_world's pair of products into a fused
/// multiply-add-subtract even with -ffp-contract=off, differently in different callers (seen
/// under -march=native).
[[gnu::noinline]] inline void gather_platform(const Design& design, const Pose& p, const Vec3& pdot,
                                              const Vec3& pddot, double* f, std::size_t stride) {
  const double c = std::cos(p.z()), sn = std::sin(p.z());
  for (std::size_t i = 0; i < 3; ++i) {
    const Leg& leg = design.legs[i];
    const Vec2 B = platform_joint_world(leg, p, c, sn);
    const Vec2 arm = B - Vec2(p.x(), p.y());
    Vec2 v_B, a_B;
    platform_joint_motion(arm, pdot, pddot, v_B, a_B);
    double* g = f + 8 * i * stride;
    g[0] = B.x(), g[stride] = B.y(), g[2 * stride] = v_B.x(), g[3 * stride] = v_B.y();
    g[4 * stride] = a_B.x(), g[5 * stride] = a_B.y(), g[6 * stride] = arm.x(), g[7 * stride] = arm.y();
  }
  f[kInPddot * stride] = pddot.x(), f[(kInPddot + 1) * stride] = pddot.y(), f[(kInPddot + 2) * stride] = pddot.z();
}

/// A flat result into SampleSensitivity.
inline void scatter(const double* f, SampleSensitivity& out) {
  for (int i = 0; i < 3; ++i) {
    out.tau(i) = f[kTau + i];
    out.force(i) = f[kForce + i];
    out.theta_dot(i) = f[kThetaDot + i];
    out.sin_gap(i) = f[kSinGap + i];
    for (int c = 0; c < 9; ++c) {
      out.dtau(i, c) = f[kDtau + 9 * i + c];
      out.dforce(i, c) = f[kDforce + 9 * i + c];
    }
    for (int d = 0; d < 3; ++d) {
      out.dtheta_dot(i, d) = f[kDthetaDot + 3 * i + d];
      out.dsin_gap(i, d) = f[kDsinGap + 3 * i + d];
    }
  }
  out.type2 = f[kType2];
  out.det_Jp = f[kDet];
  for (int c = 0; c < 9; ++c) out.dtype2(0, c) = f[kDtype2 + c];
}

}  // namespace pkmx::sensitivity
#endif

HWY_BEFORE_NAMESPACE();
namespace pkmx::sensitivity::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using DL = hn::ScalableTag<double>;
using VL = hn::Vec<DL>;
using ML = hn::Mask<DL>;

/// A sample per lane.
struct L {
  VL v;
  L() = default;  // trivial: arrays and aggregates of lanes are built without calls
  HWY_INLINE L(double x) : v(hn::Set(DL(), x)) {}  // NOLINT: constants mix freely with lanes
  HWY_INLINE explicit L(VL x) : v(x) {}
};
HWY_INLINE L operator+(L a, L b) { return L(hn::Add(a.v, b.v)); }
HWY_INLINE L operator-(L a, L b) { return L(hn::Sub(a.v, b.v)); }
HWY_INLINE L operator*(L a, L b) { return L(hn::Mul(a.v, b.v)); }
HWY_INLINE L operator/(L a, L b) { return L(hn::Div(a.v, b.v)); }
HWY_INLINE L operator-(L a) { return L(hn::Neg(a.v)); }

// The operations the model needs, on one sample (double) or on lanes (L).
HWY_INLINE double root(double a) { return std::sqrt(a); }
HWY_INLINE L root(L a) { return L(hn::Sqrt(a.v)); }
HWY_INLINE double inverse(double a) { return 1.0 / a; }
HWY_INLINE L inverse(L a) { return L(hn::Div(hn::Set(DL(), 1.0), a.v)); }
HWY_INLINE double magnitude(double a) { return std::abs(a); }
HWY_INLINE L magnitude(L a) { return L(hn::Abs(a.v)); }
HWY_INLINE bool greater(double a, double b) { return a > b; }
HWY_INLINE ML greater(L a, L b) { return hn::Gt(a.v, b.v); }
HWY_INLINE bool less(double a, double b) { return a < b; }
HWY_INLINE ML less(L a, L b) { return hn::Lt(a.v, b.v); }
HWY_INLINE bool both(bool a, bool b) { return a && b; }
HWY_INLINE ML both(ML a, ML b) { return hn::And(a, b); }
HWY_INLINE double select(bool m, double a, double b) { return m ? a : b; }
HWY_INLINE L select(ML m, L a, L b) { return L(hn::IfThenElse(m, a.v, b.v)); }

/// Forward-mode dual number with N directions over S: v + sum_k d_k eps_k.
template <int N, class S>
struct Dual {
  S v;
  std::array<S, N> d;

  Dual() = default;
  HWY_INLINE Dual(const S& value) : v(value), d{} {}  // NOLINT: constants mix freely with duals
  HWY_INLINE Dual(double value) requires(!std::is_same_v<S, double>) : v(value), d{} {}  // NOLINT
};

/// A constant next to a Dual<N, S>: S itself or a double.
template <class C, class S>
concept ConstantOf = std::is_same_v<C, S> || std::is_same_v<C, double>;

template <int N, class S>
HWY_INLINE Dual<N, S> operator+(const Dual<N, S>& a, const Dual<N, S>& b) {
  Dual<N, S> r(a.v + b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] + b.d[k];
  return r;
}
template <int N, class S>
HWY_INLINE Dual<N, S> operator-(const Dual<N, S>& a, const Dual<N, S>& b) {
  Dual<N, S> r(a.v - b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] - b.d[k];
  return r;
}
template <int N, class S>
HWY_INLINE Dual<N, S> operator-(const Dual<N, S>& a) {
  Dual<N, S> r(-a.v);
  for (int k = 0; k < N; ++k) r.d[k] = -a.d[k];
  return r;
}
template <int N, class S>
HWY_INLINE Dual<N, S> operator*(const Dual<N, S>& a, const Dual<N, S>& b) {
  Dual<N, S> r(a.v * b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] * b.v + a.v * b.d[k];
  return r;
}
template <int N, class S, class C>
  requires ConstantOf<C, S>
HWY_INLINE Dual<N, S> operator*(const C& c, const Dual<N, S>& a) {
  Dual<N, S> r(c * a.v);
  for (int k = 0; k < N; ++k) r.d[k] = c * a.d[k];
  return r;
}
template <int N, class S, class C>
  requires ConstantOf<C, S>
HWY_INLINE Dual<N, S> operator*(const Dual<N, S>& a, const C& c) {
  return c * a;
}
template <int N, class S, class C>
  requires ConstantOf<C, S>
HWY_INLINE Dual<N, S> operator+(const Dual<N, S>& a, const C& c) {
  Dual<N, S> r = a;
  r.v = a.v + c;
  return r;
}
template <int N, class S, class C>
  requires ConstantOf<C, S>
HWY_INLINE Dual<N, S> operator+(const C& c, const Dual<N, S>& a) {
  return a + c;
}
template <int N, class S, class C>
  requires ConstantOf<C, S>
HWY_INLINE Dual<N, S> operator-(const Dual<N, S>& a, const C& c) {
  Dual<N, S> r = a;
  r.v = a.v - c;
  return r;
}
template <int N, class S, class C>
  requires ConstantOf<C, S>
HWY_INLINE Dual<N, S> operator-(const C& c, const Dual<N, S>& a) {
  Dual<N, S> r(c - a.v);
  for (int k = 0; k < N; ++k) r.d[k] = -a.d[k];
  return r;
}
template <int N, class S>
HWY_INLINE Dual<N, S> inverse(const Dual<N, S>& a) {
  const S inv = inverse(a.v);
  const S s = -inv * inv;
  Dual<N, S> r(inv);
  for (int k = 0; k < N; ++k) r.d[k] = s * a.d[k];
  return r;
}
template <int N, class S>
HWY_INLINE Dual<N, S> operator/(const Dual<N, S>& a, const Dual<N, S>& b) {
  return a * inverse(b);
}
template <int N, class S>
HWY_INLINE Dual<N, S> operator/(const Dual<N, S>& a, double b) {
  return (1.0 / b) * a;
}
template <int N, class S>
HWY_INLINE Dual<N, S> root(const Dual<N, S>& a) {
  const S r0 = root(a.v);
  const S s = select(greater(r0, S(0.0)), S(0.5) / r0, S(0.0));
  Dual<N, S> r(r0);
  for (int k = 0; k < N; ++k) r.d[k] = s * a.d[k];
  return r;
}
HWY_INLINE double value(double a) { return a; }
HWY_INLINE L value(L a) { return a; }
template <int N, class S>
HWY_INLINE S value(const Dual<N, S>& a) {
  return a.v;
}

/// Plane vector of any number.
template <class T>
struct V2 {
  T x, y;
};
template <class A, class B>
HWY_INLINE auto operator+(const V2<A>& a, const V2<B>& b) {
  return V2<decltype(a.x + b.x)>{a.x + b.x, a.y + b.y};
}
template <class A, class B>
HWY_INLINE auto operator-(const V2<A>& a, const V2<B>& b) {
  return V2<decltype(a.x - b.x)>{a.x - b.x, a.y - b.y};
}
template <class K, class A>
HWY_INLINE auto operator*(const K& k, const V2<A>& a) {
  return V2<decltype(k * a.x)>{k * a.x, k * a.y};
}
template <class A, class B>
HWY_INLINE auto dot(const V2<A>& a, const V2<B>& b) {
  return a.x * b.x + a.y * b.y;
}
template <class A>
HWY_INLINE V2<A> perp(const V2<A>& a) {
  return {-a.y, a.x};
}
HWY_INLINE V2<double> plane(const Vec2& v) { return {v.x(), v.y()}; }

/// What one leg brings: its row of J_p and N, J_theta, task force, axis load, n . u, rates.
template <class T>
struct LegOut {
  std::array<T, 3> jp_row, n_row, force;
  T j_theta, axis_load, along, theta_dot, sin_gap;
};

/// One leg with its base at A = A0 + s u moving with (sdot, sddot): solve_leg, leg_rates and
/// leg_terms<true, true> (core/kinematics.hxx, core/dynamics.hxx) in any number T over S (S for
/// a leg whose axis is at rest, Dual<3, S> in its own axis state). `f` is the leg's part of the
/// sample's inputs (gather). Returns where the leg is regular: reachable, neither stretched nor
/// folded, |sin(alpha - theta)| above kSingularMargin; elsewhere its outputs mean nothing.
template <class T, class S>
HWY_INLINE auto leg_sensitivity(const Leg& leg, const S* f, double sigma, const Vec2& gravity, double inv_length,
                                const T& s, const T& sdot, const T& sddot, LegOut<T>& out) {
  const double l1 = leg.crank_length, l2 = leg.coupler_length;
  const V2<S> B{f[0], f[1]}, v_B{f[2], f[3]}, a_B{f[4], f[5]}, arm{f[6], f[7]};
  const V2<double> u = plane(leg.rail);
  const V2<T> A = plane(leg.base0) + s * u;
  const V2<T> d = B - A;
  const T dist2 = dot(d, d);
  auto ok = greater(value(dist2), S(0.0));
  const T dist = root(dist2);
  const T cos_delta = (l1 * l1 + dist2 - l2 * l2) / ((2.0 * l1) * dist);
  ok = both(ok, both(less(value(cos_delta), S(1.0)), greater(value(cos_delta), S(-1.0))));
  const T sin_delta = root(1.0 - cos_delta * cos_delta);
  const V2<T> u_gamma = inverse(dist) * d;
  const V2<T> u_theta = cos_delta * u_gamma - (sigma * sin_delta) * perp(u_gamma);
  const V2<T> M = A + l1 * u_theta;
  const V2<T> coupler = B - M;
  const T cn = root(dot(coupler, coupler));
  ok = both(ok, greater(value(cn), S(0.0)));
  const V2<T> u_alpha = inverse(cn) * coupler;
  const T sin_gap = u_theta.x * u_alpha.y - u_theta.y * u_alpha.x;
  ok = both(ok, greater(magnitude(value(sin_gap)), S(kSingularMargin)));
  const T inv_gap = inverse(sin_gap);

  // Rates of a fixed base with (v_B - v_A, a_B - a_A).
  const V2<T> v = v_B - sdot * u;
  const V2<T> a_A = sddot * u;
  const V2<T> a = a_B - a_A;
  const T theta_dot = dot(v, u_alpha) * inv_gap / l1;
  const T alpha_dot = -(dot(v, u_theta) * inv_gap) / l2;
  const V2<T> rhs = a + (l1 * theta_dot * theta_dot) * u_theta + (l2 * alpha_dot * alpha_dot) * u_alpha;
  const T theta_ddot = dot(rhs, u_alpha) * inv_gap / l1;
  const T alpha_ddot = -(dot(rhs, u_theta) * inv_gap) / l2;

  // Virtual work (dynamics.hxx detail::leg_terms<true, true>).
  const V2<double> g = plane(gravity);
  const V2<S> e_r = perp(arm);
  const V2<T> e_theta = perp(u_theta), e_alpha = perp(u_alpha);
  const double c1 = leg.crank.com * l1, c2 = leg.coupler.com * l2;
  T q_theta = leg.crank_inertia_about_base() * theta_ddot - leg.crank.mass * dot(g, c1 * e_theta);
  V2<T> a_coupler = l1 * (theta_ddot * e_theta - (theta_dot * theta_dot) * u_theta) +
                    c2 * (alpha_ddot * e_alpha - (alpha_dot * alpha_dot) * u_alpha);
  q_theta = q_theta + leg.crank.mass * dot(a_A, c1 * e_theta);
  a_coupler = a_coupler + a_A;
  const V2<T> w = leg.coupler.mass * (a_coupler - g);
  q_theta = q_theta + dot(w, l1 * e_theta);
  const T q_alpha = dot(w, c2 * e_alpha) + leg.coupler.inertia * alpha_ddot;
  const V2<T> force = ((q_theta / l1) * inv_gap) * u_alpha - ((q_alpha / l2) * inv_gap) * u_theta;
  const V2<T> n = B - M;
  const V2<T> a_crank = c1 * (theta_ddot * e_theta - (theta_dot * theta_dot) * u_theta);
  const V2<T> q_A = leg.crank.mass * (a_crank - g) + w - leg.carriage_mass * g + (leg.crank.mass + leg.carriage_mass) * a_A;

  out.force = {force.x, force.y, dot(force, e_r)};
  out.jp_row = {n.x, n.y, dot(n, e_r)};
  out.n_row = {u_alpha.x, u_alpha.y, dot(u_alpha, e_r) * inv_length};
  out.j_theta = l1 * dot(n, e_theta);
  out.axis_load = dot(q_A - force, u);
  out.along = dot(n, u);
  out.theta_dot = theta_dot;
  out.sin_gap = sin_gap;
  return ok;
}

template <class S>
using D3 = Dual<3, S>;

template <class S>
struct V3 {
  S x, y, z;
};
template <class S>
HWY_INLINE S dot3(const V3<S>& a, const V3<S>& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <class S>
HWY_INLINE V3<S> cross3(const V3<S>& a, const V3<S>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

/// One sample (S = double) or a sample per lane (S = L): values and partials into `out` (kOutFields
/// values, the partials of axes that do not move left as they are: zero). Returns where the
/// sample is regular (legs regular, J_p invertible, Type II margin above kSingularMargin).
template <class S>
HWY_INLINE auto sample_core(const Design& design, WorkingMode mode, unsigned moving, const S* in, S* out) {
  const double inv_length = 1.0 / design.characteristic_length;
  std::array<LegOut<D3<S>>, 3> legs;
  auto ok = greater(S(1.0), S(0.0));
  for (int i = 0; i < 3; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const Leg& leg = design.legs[ui];
    const S* f = in + 8 * i;
    const S* axis = in + kInAxes + 3 * i;
    const double sigma = static_cast<double>(mode.sign(i));
    if (moving & (1U << ui)) {
      D3<S> s(axis[0]), sd(axis[1]), sdd(axis[2]);
      s.d[0] = S(1.0);
      sd.d[1] = S(1.0);
      sdd.d[2] = S(1.0);
      ok = both(ok, leg_sensitivity(leg, f, sigma, design.gravity, inv_length, s, sd, sdd, legs[ui]));
    } else {
      LegOut<S> plain;
      ok = both(ok, leg_sensitivity(leg, f, sigma, design.gravity, inv_length, axis[0], axis[1], axis[2], plain));
      LegOut<D3<S>>& r = legs[ui];
      for (std::size_t j = 0; j < 3; ++j) {
        r.jp_row[j] = D3<S>(plain.jp_row[j]);
        r.n_row[j] = D3<S>(plain.n_row[j]);
        r.force[j] = D3<S>(plain.force[j]);
      }
      r.j_theta = D3<S>(plain.j_theta);
      r.axis_load = D3<S>(plain.axis_load);
      r.along = D3<S>(plain.along);
      r.theta_dot = D3<S>(plain.theta_dot);
      r.sin_gap = D3<S>(plain.sin_gap);
    }
  }
  // The task wrench: platform plus legs; J_p^T y = F by cofactors (dynamics.hxx cofactor_solve).
  // The partials by the implicit rule: a direction of leg i moves only leg i's row J_i and force
  // F_i, so J_p^T dy = dF_i - y_i dJ_i, solved with the same cofactors (nine right-hand sides of
  // three values, not the solve carried through in nine-direction duals).
  const S* pdd = in + kInPddot;
  std::array<S, 3> F{design.platform.mass * (pdd[0] - design.gravity.x()),
                     design.platform.mass * (pdd[1] - design.gravity.y()), design.platform.inertia * pdd[2]};
  std::array<V3<S>, 3> J, N;
  std::array<S, 3> norms;
  for (std::size_t i = 0; i < 3; ++i) {
    for (std::size_t j = 0; j < 3; ++j) F[j] = F[j] + legs[i].force[j].v;
    J[i] = {legs[i].jp_row[0].v, legs[i].jp_row[1].v, legs[i].jp_row[2].v};
    N[i] = {legs[i].n_row[0].v, legs[i].n_row[1].v, legs[i].n_row[2].v};
    norms[i] = root(dot3(N[i], N[i]));
  }
  const V3<S> Fv{F[0], F[1], F[2]};
  const std::array<V3<S>, 3> cof{cross3(J[1], J[2]), cross3(J[2], J[0]), cross3(J[0], J[1])};
  const S det = dot3(J[0], cof[0]);
  const std::array<V3<S>, 3> cN{cross3(N[1], N[2]), cross3(N[2], N[0]), cross3(N[0], N[1])};
  const S detN = dot3(N[0], cN[0]);
  const S norm_product = norms[0] * norms[1] * norms[2];
  const S type2 = detN / norm_product;
  ok = both(ok, both(greater(magnitude(det), S(0.0)), greater(norm_product, S(0.0))));
  ok = both(ok, greater(magnitude(type2), S(kSingularMargin)));
  const S inv_det = inverse(det);
  const std::array<S, 3> y{dot3(cof[0], Fv) * inv_det, dot3(cof[1], Fv) * inv_det, dot3(cof[2], Fv) * inv_det};
  for (std::size_t i = 0; i < 3; ++i) {
    const LegOut<D3<S>>& leg = legs[i];
    out[kTau + i] = leg.j_theta.v * y[i];
    out[kForce + i] = leg.axis_load.v + y[i] * leg.along.v;
    out[kThetaDot + i] = leg.theta_dot.v;
    out[kSinGap + i] = leg.sin_gap.v;
    if (!(moving & (1U << i))) continue;  // its partials stay zero
    for (std::size_t d = 0; d < 3; ++d) {
      const V3<S> dJ{leg.jp_row[0].d[d], leg.jp_row[1].d[d], leg.jp_row[2].d[d]};
      const V3<S> dN{leg.n_row[0].d[d], leg.n_row[1].d[d], leg.n_row[2].d[d]};
      const V3<S> rhs{leg.force[0].d[d] - y[i] * dJ.x, leg.force[1].d[d] - y[i] * dJ.y, leg.force[2].d[d] - y[i] * dJ.z};
      const std::array<S, 3> dy{dot3(cof[0], rhs) * inv_det, dot3(cof[1], rhs) * inv_det, dot3(cof[2], rhs) * inv_det};
      const std::size_t col = 3 * i + d;
      for (std::size_t k = 0; k < 3; ++k) {
        out[kDtau + 9 * k + col] = legs[k].j_theta.v * dy[k];
        out[kDforce + 9 * k + col] = dy[k] * legs[k].along.v;
      }
      out[kDtau + 9 * i + col] = out[kDtau + 9 * i + col] + leg.j_theta.d[d] * y[i];
      out[kDforce + 9 * i + col] = out[kDforce + 9 * i + col] + (leg.axis_load.d[d] + y[i] * leg.along.d[d]);
      // type2 = det N / prod |N_k|: d det N = (N_{i+1} x N_{i+2}) . dN_i, d|N_i| = N_i . dN_i / |N_i|.
      out[kDtype2 + col] = dot3(cN[i], dN) / norm_product - type2 * dot3(N[i], dN) / (norms[i] * norms[i]);
      out[kDthetaDot + 3 * i + d] = leg.theta_dot.d[d];
      out[kDsinGap + 3 * i + d] = leg.sin_gap.d[d];
    }
  }
  out[kType2] = type2;
  out[kDet] = det;
  return ok;
}

bool SampleScalar(const Design& design, WorkingMode mode, const Pose& p, const Vec3& pdot, const Vec3& pddot,
                  const AxisMotion& axes, unsigned moving, SampleSensitivity& out) {
  double in[kInFields], f[kOutFields] = {};
  gather_platform(design, p, pdot, pddot, in, 1);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto ii = static_cast<Eigen::Index>(i);
    in[kInAxes + 3 * i] = design.legs[i].offset;
    in[kInAxes + 3 * i + 1] = axes.s_dot(ii);
    in[kInAxes + 3 * i + 2] = axes.s_ddot(ii);
  }
  const bool ok = sample_core<double>(design, mode, moving, in, f);
  if (ok) scatter(f, out);
  return ok;
}

void SampleLanes(const Design& design, WorkingMode mode, const double* path, const double* const* axes,
                 std::size_t samples, const std::uint32_t* where, std::size_t n, unsigned moving, double* table,
                 std::uint8_t* ok) {
  const DL dl;
  const std::size_t lanes = hn::Lanes(dl);
  constexpr std::size_t kMax = hn::MaxLanes(DL());
  alignas(64) double column[kMax];
  L in[kInFields], f[kOutFields];
  const double* fields[kInFields];
  for (int c = 0; c < kInAxes; ++c) fields[c] = path + static_cast<std::size_t>(c) * samples;
  for (int c = 0; c < 9; ++c) fields[kInAxes + c] = axes[c];
  for (std::size_t g = 0; g < n; g += lanes) {
    const std::size_t m = std::min(lanes, n - g);
    // Samples side by side are loaded and stored whole; others one by one, the unused lanes
    // repeating the group's first sample (regular numbers, never stored).
    const std::size_t k0 = where ? where[g] : g;
    const bool run = m == lanes && (!where || where[g + m - 1] == k0 + m - 1);
    for (int c = 0; c < kInFields; ++c) {
      if (run) {
        in[c] = L(hn::LoadU(dl, fields[c] + k0));
        continue;
      }
      for (std::size_t l = 0; l < lanes; ++l) column[l] = fields[c][where ? where[g + (l < m ? l : 0)] : g + (l < m ? l : 0)];
      in[c] = L(hn::Load(dl, column));
    }
    for (L& v : f) v = L(hn::Zero(dl));
    const ML regular = sample_core<L>(design, mode, moving, in, f);
    alignas(8) std::uint8_t bits[8] = {};
    hn::StoreMaskBits(dl, regular, bits);
    for (std::size_t l = 0; l < m; ++l) ok[where ? where[g + l] : g + l] = (bits[l / 8] >> (l % 8)) & 1U;
    for (int c = 0; c < kOutFields; ++c) {
      double* dst = table + static_cast<std::size_t>(c) * samples;
      if (run) {
        hn::StoreU(f[c].v, dl, dst + k0);
        continue;
      }
      hn::Store(f[c].v, dl, column);
      for (std::size_t l = 0; l < m; ++l) dst[where ? where[g + l] : g + l] = column[l];
    }
  }
}

}  // namespace pkmx::sensitivity::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pkmx {

namespace sensitivity {
HWY_EXPORT(SampleLanes);

bool one(const Design& design, WorkingMode mode, const Pose& p, const Vec3& pdot, const Vec3& pddot,
         const AxisMotion& axes, unsigned moving, SampleSensitivity& out) {
  return HWY_STATIC_DISPATCH(SampleScalar)(design, mode, p, pdot, pddot, axes, moving, out);
}
void many(const Design& design, WorkingMode mode, const double* path, const double* const* axes, std::size_t samples,
          const std::uint32_t* where, std::size_t n, unsigned moving, double* table, std::uint8_t* ok) {
  HWY_DYNAMIC_DISPATCH(SampleLanes)(design, mode, path, axes, samples, where, n, moving, table, ok);
}
}  // namespace sensitivity

bool sample_sensitivity(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot, WorkingMode mode,
                        const AxisMotion& axes, SampleSensitivity& out, unsigned moving) {
  return sensitivity::one(design, mode, p, pdot, pddot, axes, moving, out);
}

SensitivityPath::SensitivityPath(const Design& design, const SampledTrajectory& traj)
    : f_(static_cast<std::size_t>(kFields) * traj.size()), n_(traj.size()) {
  for (std::size_t k = 0; k < n_; ++k) sensitivity::gather_platform(design, traj.p[k], traj.pdot[k], traj.pddot[k], &f_[k], n_);
}

AxisSeries::AxisSeries(std::size_t samples) : n_(samples) {
  for (auto& c : f_) c.assign(samples, 0.0);
}

void sample_sensitivities(const Design& design, WorkingMode mode, const SensitivityPath& path, const AxisSeries& axes,
                          std::span<const std::uint32_t> where, SensitivityTable& out, std::span<std::uint8_t> ok,
                          unsigned moving) {
  if (axes.samples() != path.samples() || out.samples() != path.samples() || ok.size() < path.samples())
    throw std::invalid_argument("sample_sensitivities: the path, axes, table and flags differ in their samples");
  if (!where.empty() && where.back() >= path.samples())
    throw std::invalid_argument("sample_sensitivities: a sample past the trajectory's end");
  const double* columns[9];
  for (int c = 0; c < 9; ++c) columns[c] = axes.column(c);
  const std::size_t n = where.empty() ? path.samples() : where.size();
  sensitivity::many(design, mode, path.data(), columns, path.samples(), where.empty() ? nullptr : where.data(), n,
                    moving, out.data(), ok.data());
}

SensitivityTable::SensitivityTable(std::size_t samples)
    : f_(std::make_unique_for_overwrite<double[]>(static_cast<std::size_t>(kFields) * samples)), n_(samples) {}

}  // namespace pkmx
#endif
