#include "engine/online_gradient.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/evaluate.hpp"

namespace pkmx {

namespace {

/// Forward-mode dual number with N directions: v + sum_k d_k eps_k.
template <int N>
struct Dual {
  double v = 0.0;
  std::array<double, N> d{};

  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: constants mix freely with duals
};

template <int N>
inline Dual<N> operator+(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r(a.v + b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] + b.d[k];
  return r;
}
template <int N>
inline Dual<N> operator-(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r(a.v - b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] - b.d[k];
  return r;
}
template <int N>
inline Dual<N> operator-(const Dual<N>& a) {
  Dual<N> r(-a.v);
  for (int k = 0; k < N; ++k) r.d[k] = -a.d[k];
  return r;
}
template <int N>
inline Dual<N> operator*(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r(a.v * b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] * b.v + a.v * b.d[k];
  return r;
}
template <int N>
inline Dual<N> operator*(double a, const Dual<N>& b) {
  Dual<N> r(a * b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a * b.d[k];
  return r;
}
template <int N>
inline Dual<N> operator*(const Dual<N>& b, double a) {
  return a * b;
}
template <int N>
inline Dual<N> operator+(const Dual<N>& a, double b) {
  Dual<N> r = a;
  r.v += b;
  return r;
}
template <int N>
inline Dual<N> operator+(double b, const Dual<N>& a) {
  return a + b;
}
template <int N>
inline Dual<N> operator-(const Dual<N>& a, double b) {
  Dual<N> r = a;
  r.v -= b;
  return r;
}
template <int N>
inline Dual<N> operator-(double b, const Dual<N>& a) {
  return -a + b;
}
template <int N>
inline Dual<N> inverse(const Dual<N>& a) {
  const double inv = 1.0 / a.v;
  Dual<N> r(inv);
  const double s = -inv * inv;
  for (int k = 0; k < N; ++k) r.d[k] = s * a.d[k];
  return r;
}
template <int N>
inline Dual<N> operator/(const Dual<N>& a, const Dual<N>& b) {
  return a * inverse(b);
}
template <int N>
inline Dual<N> operator/(const Dual<N>& a, double b) {
  return (1.0 / b) * a;
}
template <int N>
inline Dual<N> sqrt(const Dual<N>& a) {
  const double r0 = std::sqrt(a.v);
  Dual<N> r(r0);
  const double s = r0 > 0.0 ? 0.5 / r0 : 0.0;
  for (int k = 0; k < N; ++k) r.d[k] = s * a.d[k];
  return r;
}
inline double value(double a) { return a; }
inline double inverse(double a) { return 1.0 / a; }
using std::sqrt;
template <int N>
inline double value(const Dual<N>& a) {
  return a.v;
}

/// Plane vector of any scalar.
template <class T>
struct V2 {
  T x, y;
};
template <class T>
inline V2<T> operator+(const V2<T>& a, const V2<T>& b) {
  return {a.x + b.x, a.y + b.y};
}
template <class T>
inline V2<T> operator-(const V2<T>& a, const V2<T>& b) {
  return {a.x - b.x, a.y - b.y};
}
template <class T, class S>
inline V2<T> operator*(const S& s, const V2<T>& a) {
  return {s * a.x, s * a.y};
}
template <class T>
inline T dot(const V2<T>& a, const V2<T>& b) {
  return a.x * b.x + a.y * b.y;
}
template <class T>
inline V2<T> perp(const V2<T>& a) {
  return {-a.y, a.x};
}
template <class T>
inline V2<T> lift(const Vec2& v) {
  return {T(v.x()), T(v.y())};
}

/// What one leg brings: its row of J_p and N, J_theta, task force, axis load, n . u, rates.
template <class T>
struct LegOut {
  std::array<T, 3> jp_row, n_row, force;
  T j_theta, axis_load, along, theta_dot, sin_gap;
};

/// One leg with its base at A = A0 + s u moving with (sdot, sddot): solve_leg, leg_rates and
/// leg_terms<true, true> (core/kinematics.hxx, core/dynamics.hxx) in any scalar.
template <class T>
bool leg_generic(const Leg& leg, const Vec2& B_, const Vec2& v_B_, const Vec2& a_B_, const Vec2& arm_, int sign,
                 const Vec2& gravity_, double inv_length, const T& s, const T& sdot, const T& sddot, LegOut<T>& out) {
  const double l1 = leg.crank_length, l2 = leg.coupler_length;
  const V2<T> u = lift<T>(leg.rail);
  const V2<T> A = lift<T>(leg.base0) + s * u;
  const V2<T> B = lift<T>(B_);
  const V2<T> d = B - A;
  const T dist2 = dot(d, d);
  if (!(value(dist2) > 0.0)) return false;
  const T dist = sqrt(dist2);
  T cos_delta = (l1 * l1 + dist2 - l2 * l2) / (2.0 * l1 * dist);
  if (value(cos_delta) >= 1.0 || value(cos_delta) <= -1.0) return false;  // stretched or folded: Type I
  const T sin_delta = sqrt(1.0 - cos_delta * cos_delta);
  const V2<T> u_gamma = inverse(dist) * d;
  const double sigma = static_cast<double>(sign);
  const V2<T> u_theta = cos_delta * u_gamma - (sigma * sin_delta) * perp(u_gamma);
  const V2<T> M = A + l1 * u_theta;
  const V2<T> coupler = B - M;
  const T cn = sqrt(dot(coupler, coupler));
  if (!(value(cn) > 0.0)) return false;
  const V2<T> u_alpha = inverse(cn) * coupler;
  const T sin_gap = u_theta.x * u_alpha.y - u_theta.y * u_alpha.x;
  if (!(std::abs(value(sin_gap)) > 0.0)) return false;
  const T inv_gap = inverse(sin_gap);

  // Rates of a fixed base with (v_B - v_A, a_B - a_A).
  const V2<T> v = lift<T>(v_B_) - sdot * u;
  const V2<T> a_A = sddot * u;
  const V2<T> a = lift<T>(a_B_) - a_A;
  const T theta_dot = dot(v, u_alpha) * inv_gap / l1;
  const T alpha_dot = -(dot(v, u_theta) * inv_gap) / l2;
  const V2<T> rhs = a + (l1 * theta_dot * theta_dot) * u_theta + (l2 * alpha_dot * alpha_dot) * u_alpha;
  const T theta_ddot = dot(rhs, u_alpha) * inv_gap / l1;
  const T alpha_ddot = -(dot(rhs, u_theta) * inv_gap) / l2;

  // Virtual work (dynamics.hxx detail::leg_terms<true, true>).
  const V2<T> g = lift<T>(gravity_);
  const V2<T> arm = lift<T>(arm_);
  const V2<T> e_r = perp(arm);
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
  const V2<T> f = ((q_theta / l1) * inv_gap) * u_alpha - ((q_alpha / l2) * inv_gap) * u_theta;
  const V2<T> n = B - M;
  const V2<T> a_crank = c1 * (theta_ddot * e_theta - (theta_dot * theta_dot) * u_theta);
  const V2<T> q_A = leg.crank.mass * (a_crank - g) + w - leg.carriage_mass * g + (leg.crank.mass + leg.carriage_mass) * a_A;

  out.force = {f.x, f.y, dot(f, e_r)};
  out.jp_row = {n.x, n.y, dot(n, e_r)};
  out.n_row = {u_alpha.x, u_alpha.y, dot(u_alpha, e_r) * inv_length};
  out.j_theta = l1 * dot(n, e_theta);
  out.axis_load = dot(q_A - f, u);
  out.along = dot(n, u);
  out.theta_dot = theta_dot;
  out.sin_gap = sin_gap;
  return true;
}

using D3 = Dual<3>;

double dot3(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross3(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

/// A leg's values as a dual with zero partials.
LegOut<D3> constant(const LegOut<double>& a) {
  LegOut<D3> r;
  for (std::size_t j = 0; j < 3; ++j) {
    r.jp_row[j] = D3(a.jp_row[j]);
    r.n_row[j] = D3(a.n_row[j]);
    r.force[j] = D3(a.force[j]);
  }
  r.j_theta = D3(a.j_theta);
  r.axis_load = D3(a.axis_load);
  r.along = D3(a.along);
  r.theta_dot = D3(a.theta_dot);
  r.sin_gap = D3(a.sin_gap);
  return r;
}

}  // namespace

bool sample_sensitivity(const Design& design, const Pose& p, const Vec3& pdot, const Vec3& pddot, WorkingMode mode,
                        const AxisMotion& axes, SampleSensitivity& out, unsigned moving) {
  const double c = std::cos(p.z()), sn = std::sin(p.z());
  std::array<LegOut<D3>, 3> legs;
  for (int i = 0; i < 3; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const Leg& leg = design.legs[ui];
    const Vec2 B = platform_joint_world(leg, p, c, sn);
    const Vec2 arm = B - Vec2(p.x(), p.y());
    Vec2 v_B, a_B;
    platform_joint_motion(arm, pdot, pddot, v_B, a_B);
    const double inv_length = 1.0 / design.characteristic_length;
    if (moving & (1U << ui)) {
      D3 s(leg.offset), sd(axes.s_dot(i)), sdd(axes.s_ddot(i));
      s.d[0] = 1.0;
      sd.d[1] = 1.0;
      sdd.d[2] = 1.0;
      if (!leg_generic(leg, B, v_B, a_B, arm, mode.sign(i), design.gravity, inv_length, s, sd, sdd, legs[ui])) return false;
    } else {
      LegOut<double> plain;
      if (!leg_generic(leg, B, v_B, a_B, arm, mode.sign(i), design.gravity, inv_length, leg.offset, axes.s_dot(i),
                       axes.s_ddot(i), plain))
        return false;
      legs[ui] = constant(plain);
    }
    if (!(std::abs(legs[ui].sin_gap.v) > kSingularMargin)) return false;
  }
  // The task wrench: platform plus legs; J_p^T y = F by cofactors (dynamics.hxx cofactor_solve).
  // The partials by the implicit rule: a direction of leg i moves only leg i's row J_i and force
  // F_i, so J_p^T dy = dF_i - y_i dJ_i, solved with the same cofactors (nine right-hand sides
  // of three values, not the solve carried through in nine-direction duals).
  Vec3 F(design.platform.mass * (pddot.x() - design.gravity.x()), design.platform.mass * (pddot.y() - design.gravity.y()),
         design.platform.inertia * pddot.z());
  std::array<Vec3, 3> J, N;
  std::array<double, 3> norms{};
  double row_norms = 1.0;
  for (std::size_t i = 0; i < 3; ++i) {
    for (std::size_t j = 0; j < 3; ++j) {
      F[static_cast<Eigen::Index>(j)] = F[static_cast<Eigen::Index>(j)] + legs[i].force[j].v;
      J[i][static_cast<Eigen::Index>(j)] = legs[i].jp_row[j].v;
      N[i][static_cast<Eigen::Index>(j)] = legs[i].n_row[j].v;
    }
    norms[i] = std::sqrt(dot3(N[i], N[i]));
    row_norms *= norms[i];
  }
  const std::array<Vec3, 3> cof{cross3(J[1], J[2]), cross3(J[2], J[0]), cross3(J[0], J[1])};
  const double det = dot3(J[0], cof[0]);
  if (!(std::abs(det) > 0.0)) return false;
  const std::array<Vec3, 3> cN{cross3(N[1], N[2]), cross3(N[2], N[0]), cross3(N[0], N[1])};
  const double detN = dot3(N[0], cN[0]);
  const double norm_product = norms[0] * norms[1] * norms[2];
  const double type2 = detN / norm_product;
  if (!(std::abs(type2) > kSingularMargin) || !(row_norms > 0.0)) return false;
  const double inv_det = 1.0 / det;
  const Vec3 y(dot3(cof[0], F) * inv_det, dot3(cof[1], F) * inv_det, dot3(cof[2], F) * inv_det);
  out.dtau.setZero();
  out.dforce.setZero();
  out.dtype2.setZero();
  out.dtheta_dot.setZero();
  out.dsin_gap.setZero();
  for (std::size_t i = 0; i < 3; ++i) {
    const auto ii = static_cast<Eigen::Index>(i);
    const LegOut<D3>& leg = legs[i];
    out.tau(ii) = leg.j_theta.v * y(ii);
    out.force(ii) = leg.axis_load.v + y(ii) * leg.along.v;
    out.theta_dot(ii) = leg.theta_dot.v;
    out.sin_gap(ii) = leg.sin_gap.v;
    if (!(moving & (1U << i))) continue;  // its partials are zero
    for (std::size_t d = 0; d < 3; ++d) {
      const Vec3 dJ(leg.jp_row[0].d[d], leg.jp_row[1].d[d], leg.jp_row[2].d[d]);
      const Vec3 dF(leg.force[0].d[d], leg.force[1].d[d], leg.force[2].d[d]);
      const Vec3 dN(leg.n_row[0].d[d], leg.n_row[1].d[d], leg.n_row[2].d[d]);
      const Vec3 rhs = dF - y(ii) * dJ;
      const Vec3 dy(dot3(cof[0], rhs) * inv_det, dot3(cof[1], rhs) * inv_det, dot3(cof[2], rhs) * inv_det);
      const auto col = static_cast<Eigen::Index>(3 * i + d);
      for (std::size_t k = 0; k < 3; ++k) {
        const auto kk = static_cast<Eigen::Index>(k);
        out.dtau(kk, col) = legs[k].j_theta.v * dy(kk);
        out.dforce(kk, col) = dy(kk) * legs[k].along.v;
      }
      out.dtau(ii, col) += leg.j_theta.d[d] * y(ii);
      out.dforce(ii, col) += leg.axis_load.d[d] + y(ii) * leg.along.d[d];
      // type2 = det N / prod |N_k|: d det N = (N_{i+1} x N_{i+2}) . dN_i, d|N_i| = N_i . dN_i / |N_i|.
      out.dtype2(0, col) = dot3(cN[i], dN) / norm_product - type2 * dot3(N[i], dN) / (norms[i] * norms[i]);
      out.dtheta_dot(ii, static_cast<Eigen::Index>(d)) = leg.theta_dot.d[d];
      out.dsin_gap(ii, static_cast<Eigen::Index>(d)) = leg.sin_gap.d[d];
    }
  }
  out.type2 = type2;
  out.det_Jp = det;
  return true;
}

}  // namespace pkmx
