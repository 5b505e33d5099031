#include "core/axis_path.hpp"

#include <algorithm>
#include <cmath>
#include <cassert>
#include <stdexcept>

#include <Eigen/Dense>
#include <string>

#include "core/pose_kernel.hpp"

namespace pkmx {

namespace {

constexpr int kP = kAxisPathDegree;

/// Full control point index (0 .. k + 3) -> free control value index (0 .. k - 1).
int free_index(int full, int knots) {
  if (full <= 2) return 0;
  if (full >= knots + 1) return knots - 1;
  return full - 2;
}

}  // namespace

AxisPathBasis::AxisPathBasis(int knots, double duration) : knots_(knots), duration_(duration) {
  if (knots < kMinAxisKnots || knots > kMaxAxisKnots) {
    throw std::invalid_argument("axis path: expected " + std::to_string(kMinAxisKnots) + " to " +
                                std::to_string(kMaxAxisKnots) + " control values, got " + std::to_string(knots));
  }
  if (!(duration > 0.0)) throw std::invalid_argument("axis path: expected a positive duration");
  n_control_ = knots + 4;
  // Clamped: p + 1 zeros, k - 2 uniform interior knots, p + 1 times T.
  int m = 0;
  for (int j = 0; j <= kP; ++j) knot_vector_[static_cast<std::size_t>(m++)] = 0.0;
  for (int j = 1; j <= knots - 2; ++j) {
    knot_vector_[static_cast<std::size_t>(m++)] = duration * static_cast<double>(j) / static_cast<double>(knots - 1);
  }
  for (int j = 0; j <= kP; ++j) knot_vector_[static_cast<std::size_t>(m++)] = duration;
}

int AxisPathBasis::weights(double t, std::array<std::array<double, kMaxAxisKnots>, 3>& w, int& count) const {
  const auto& U = knot_vector_;
  const int n = n_control_ - 1;  // last control point index
  t = std::clamp(t, 0.0, duration_);
  // Knot span: U[span] <= t < U[span + 1], the last non-empty span at t = T.
  int span = n;
  if (t < duration_) {
    span = kP;
    while (span < n && !(t < U[static_cast<std::size_t>(span + 1)])) ++span;
  }
  // Basis functions and their first two derivatives (Piegl & Tiller, The NURBS Book, A2.3).
  double ndu[kP + 1][kP + 1];
  double left[kP + 1], right[kP + 1];
  ndu[0][0] = 1.0;
  for (int j = 1; j <= kP; ++j) {
    left[j] = t - U[static_cast<std::size_t>(span + 1 - j)];
    right[j] = U[static_cast<std::size_t>(span + j)] - t;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      ndu[j][r] = right[r + 1] + left[j - r];
      const double temp = ndu[r][j - 1] / ndu[j][r];
      ndu[r][j] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    ndu[j][j] = saved;
  }
  constexpr int kDers = 2;
  double ders[kDers + 1][kP + 1];
  for (int j = 0; j <= kP; ++j) ders[0][j] = ndu[j][kP];
  double a[2][kP + 1];
  for (int r = 0; r <= kP; ++r) {
    int s1 = 0, s2 = 1;
    a[0][0] = 1.0;
    for (int k = 1; k <= kDers; ++k) {
      double d = 0.0;
      const int rk = r - k, pk = kP - k;
      if (r >= k) {
        a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
        d = a[s2][0] * ndu[rk][pk];
      }
      const int j1 = rk >= -1 ? 1 : -rk;
      const int j2 = (r - 1 <= pk) ? k - 1 : kP - r;
      for (int j = j1; j <= j2; ++j) {
        a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j];
        d += a[s2][j] * ndu[rk + j][pk];
      }
      if (r <= pk) {
        a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
        d += a[s2][k] * ndu[r][pk];
      }
      ders[k][r] = d;
      std::swap(s1, s2);
    }
  }
  double factor = kP;
  for (int k = 1; k <= kDers; ++k) {
    for (int j = 0; j <= kP; ++j) ders[k][j] *= factor;
    factor *= kP - k;
  }
  // Fold the repeated control points onto the free values.
  const int first = free_index(span - kP, knots_);
  const int last = free_index(span, knots_);
  for (int d = 0; d <= kDers; ++d) {
    for (int j = first; j <= last; ++j) w[static_cast<std::size_t>(d)][static_cast<std::size_t>(j)] = 0.0;
    for (int j = 0; j <= kP; ++j) {
      w[static_cast<std::size_t>(d)][static_cast<std::size_t>(free_index(span - kP + j, knots_))] += ders[d][j];
    }
  }
  count = last - first + 1;
  return first;
}

AxisState AxisPathBasis::evaluate(std::span<const double> values, double t) const {
  std::array<std::array<double, kMaxAxisKnots>, 3> w;
  int count = 0;
  const int first = weights(t, w, count);
  const double ref = values[static_cast<std::size_t>(first)];
  AxisState out;
  for (int j = first + 1; j < first + count; ++j) {
    const double v = values[static_cast<std::size_t>(j)] - ref;
    out.s += w[0][static_cast<std::size_t>(j)] * v;
    out.s_dot += w[1][static_cast<std::size_t>(j)] * v;
    out.s_ddot += w[2][static_cast<std::size_t>(j)] * v;
  }
  out.s += ref;
  return out;
}

AxisPathTable::AxisPathTable(const AxisPathBasis& basis, std::span<const double> times)
    : samples_(times.size()), knots_(basis.knots()) {
  const std::size_t k = static_cast<std::size_t>(knots_);
  weights_.assign(samples_ * 3 * k, 0.0);
  first_.resize(samples_);
  count_.resize(samples_);
  std::array<std::array<double, kMaxAxisKnots>, 3> w;
  for (std::size_t m = 0; m < samples_; ++m) {
    int count = 0;
    const int first = basis.weights(times[m], w, count);
    first_[m] = first;
    count_[m] = count;
    for (std::size_t d = 0; d < 3; ++d) {
      for (int j = first; j < first + count; ++j) {
        weights_[(m * 3 + d) * k + static_cast<std::size_t>(j)] = w[d][static_cast<std::size_t>(j)];
      }
    }
  }
  // The states at the knots (continuous_extremes).
  interval_ = basis.duration() / static_cast<double>(knots_ - 1);
  knot_weights_.assign(k * 3 * k, 0.0);
  knot_first_.resize(k);
  knot_count_.resize(k);
  for (std::size_t j = 0; j < k; ++j) {
    int count = 0;
    const double tj = j + 1 == k ? basis.duration() : interval_ * static_cast<double>(j);
    const int first = basis.weights(tj, w, count);
    knot_first_[j] = first;
    knot_count_[j] = count;
    for (std::size_t d = 0; d < 3; ++d)
      for (int c = first; c < first + count; ++c)
        knot_weights_[(j * 3 + d) * k + static_cast<std::size_t>(c)] = w[d][static_cast<std::size_t>(c)];
  }
  // Rows of samples_ + kMaxBlock (zeros past the end): a block's lanes never read past its row.
  const std::size_t stride = samples_ + kMaxBlock;
  weights_by_sample_.assign(stride * 3 * k, 0.0);
  for (std::size_t m = 0; m < samples_; ++m)
    for (std::size_t c = 0; c < 3 * k; ++c) weights_by_sample_[c * stride + m] = weights_[m * 3 * k + c];
}

void AxisPathTable::at_block(std::size_t m0, std::size_t count, std::span<const double> values, double* s,
                             double* s_dot, double* s_ddot) const {
  assert(count <= kMaxBlock && m0 + count <= samples_);
  const std::size_t k = static_cast<std::size_t>(knots_);
  // The sums in SIMD lanes (pose_kernel::path_sums), into local arrays of kMaxBlock (the lanes
  // past count, up to the lane count, are computed and ignored).
  alignas(64) std::array<double, kMaxBlock> ref, p, v1, v2;
  for (std::size_t j = count; j < std::min(kMaxBlock, (count + 7) / 8 * 8); ++j) ref[j] = 0.0;
  int lo = knots_, hi = 0;
  for (std::size_t j = 0; j < count; ++j) {
    const int first = first_[m0 + j];
    lo = std::min(lo, first);
    hi = std::max(hi, first + count_[m0 + j]);
    ref[j] = values[static_cast<std::size_t>(first)];
  }
  pose_kernel::path_sums(&weights_by_sample_[m0], samples_ + kMaxBlock, k, lo, hi, values.data(), ref.data(), count,
                         p.data(), v1.data(), v2.data());
  for (std::size_t j = 0; j < count; ++j) {
    s[j] = p[j] + ref[j];
    s_dot[j] = v1[j];
    s_ddot[j] = v2[j];
  }
}

namespace {

// A polynomial's value at u (coefficients c[0] + c[1] u + ...), Horner.
template <std::size_t N>
double horner(const std::array<double, N>& c, double u) {
  double v = c[N - 1];
  for (std::size_t i = N - 1; i-- > 0;) v = v * u + c[i];
  return v;
}

// The largest of the Bernstein coefficients' magnitudes on [0, 1] of the polynomial with power
// coefficients c: a bound of |p| there (the convex hull of the Bernstein polygon).
template <std::size_t N>
double bernstein_bound(const std::array<double, N>& c) {
  constexpr std::size_t n = N - 1;
  double bound = 0.0;
  for (std::size_t i = 0; i <= n; ++i) {
    // b_i = sum_{j <= i} C(i, j) / C(n, j) c_j
    double b = 0.0, ratio = 1.0;  // C(i, j) / C(n, j) at j = 0
    for (std::size_t j = 0; j <= i; ++j) {
      b += ratio * c[j];
      ratio *= static_cast<double>(i - j) / static_cast<double>(n - j);
    }
    bound = std::max(bound, std::abs(b));
  }
  return bound;
}

// The roots in (0, 1) of a + b u + c u^2 (at most 2, ascending, written to r; returns how many).
int quadratic_roots(double a, double b, double c, std::array<double, 2>& r) {
  int n = 0;
  auto keep = [&](double u) {
    if (u > 0.0 && u < 1.0) r[static_cast<std::size_t>(n++)] = u;
  };
  if (c == 0.0) {
    if (b != 0.0) keep(-a / b);
    return n;
  }
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return 0;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  if (q != 0.0) keep(a / q);
  keep(q / c);
  if (n == 2 && r[0] > r[1]) std::swap(r[0], r[1]);
  return n;
}

}  // namespace

namespace {

// The extremes of |sdot| and |sddot| on one knot interval of length h from the states at its
// knots (p, v h, a h^2 at u = 0 and u = 1), where they can exceed the floors (Bernstein bounds
// first): the values above the floors and their u, or the floors and u = -1.
struct IntervalExtremes {
  double speed, accel, speed_u = -1.0, accel_u = -1.0;
};
IntervalExtremes interval_extremes_of(double p0, double v0, double a0, double p1, double v1, double a1, double h,
                                      double speed_floor, double accel_floor) {
  IntervalExtremes out{speed_floor, accel_floor};
  // The quintic Hermite polynomial of (p, v, a) at u = 0 and u = 1.
  const double dp = p1 - p0;
  const double c3 = 10.0 * dp - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
  const double c4 = -15.0 * dp + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
  const double c5 = 6.0 * dp - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1;
  const std::array<double, 5> speed{v0, a0, 3.0 * c3, 4.0 * c4, 5.0 * c5};  // h sdot(u)
  const std::array<double, 4> accel{a0, 6.0 * c3, 12.0 * c4, 20.0 * c5};    // h^2 sddot(u)
  const std::array<double, 3> jerk{6.0 * c3, 24.0 * c4, 60.0 * c5};         // h^3 d3s/dt3(u)
  std::array<double, 2> r{};
  const int n_jerk = quadratic_roots(jerk[0], jerk[1], jerk[2], r);
  // |sddot|: its extremes at the ends or where the jerk vanishes.
  if (bernstein_bound(accel) / (h * h) > out.accel) {
    std::array<double, 4> u{0.0, 1.0, 0.0, 0.0};
    for (int i = 0; i < n_jerk; ++i) u[static_cast<std::size_t>(2 + i)] = r[static_cast<std::size_t>(i)];
    for (int i = 0; i < 2 + n_jerk; ++i) {
      const double x = std::abs(horner(accel, u[static_cast<std::size_t>(i)])) / (h * h);
      if (x > out.accel) {
        out.accel = x;
        out.accel_u = u[static_cast<std::size_t>(i)];
      }
    }
  }
  // |sdot|: at the ends or where sddot vanishes, a root on each monotone piece of the cubic
  // (split where the jerk vanishes), by bisection.
  if (bernstein_bound(speed) / h > out.speed) {
    std::array<double, 4> edge{0.0, 1.0, 1.0, 1.0};
    for (int i = 0; i < n_jerk; ++i) edge[static_cast<std::size_t>(1 + i)] = r[static_cast<std::size_t>(i)];
    edge[static_cast<std::size_t>(1 + n_jerk)] = 1.0;
    std::array<double, 5> u{0.0, 1.0, 0.0, 0.0, 0.0};
    int m = 2;
    for (int piece = 0; piece <= n_jerk; ++piece) {
      double lo = edge[static_cast<std::size_t>(piece)], hi = edge[static_cast<std::size_t>(piece + 1)];
      double flo = horner(accel, lo);
      const double fhi = horner(accel, hi);
      if (!(flo * fhi < 0.0)) continue;
      for (int it = 0; it < 60 && hi - lo > 1e-15; ++it) {
        const double mid = 0.5 * (lo + hi), fm = horner(accel, mid);
        if ((fm < 0.0) == (flo < 0.0)) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      u[static_cast<std::size_t>(m++)] = 0.5 * (lo + hi);
    }
    for (int i = 0; i < m; ++i) {
      const double x = std::abs(horner(speed, u[static_cast<std::size_t>(i)])) / h;
      if (x > out.speed) {
        out.speed = x;
        out.speed_u = u[static_cast<std::size_t>(i)];
      }
    }
  }
  return out;
}

}  // namespace

void AxisPathTable::knot_state(std::size_t j, std::span<const double> values, double& p, double& v, double& a) const {
  const std::size_t k = static_cast<std::size_t>(knots_);
  const double* w = &knot_weights_[j * 3 * k];
  const int first = knot_first_[j], last = first + knot_count_[j];
  // Relative to the first value, as at(): equal values give exactly that value and zero rates.
  const double ref = values[static_cast<std::size_t>(first)];
  p = v = a = 0.0;
  for (int c = first + 1; c < last; ++c) {
    const auto ci = static_cast<std::size_t>(c);
    const double x = values[ci] - ref;
    p += w[ci] * x;
    v += w[k + ci] * x;
    a += w[2 * k + ci] * x;
  }
  p += ref;
  v *= interval_;
  a *= interval_ * interval_;
}

AxisPathTable::Extremes AxisPathTable::continuous_extremes(std::span<const double> values, double speed_floor,
                                                           double accel_floor) const {
  Extremes out;
  out.speed = speed_floor;
  out.accel = accel_floor;
  const std::size_t k = static_cast<std::size_t>(knots_);
  if (k < 2 || values.size() != k) return out;
  const double h = interval_;
  double p0 = 0.0, v0 = 0.0, a0 = 0.0;
  knot_state(0, values, p0, v0, a0);
  for (std::size_t j = 0; j + 1 < k; ++j) {
    double p1 = 0.0, v1 = 0.0, a1 = 0.0;
    knot_state(j + 1, values, p1, v1, a1);
    const IntervalExtremes e = interval_extremes_of(p0, v0, a0, p1, v1, a1, h, out.speed, out.accel);
    const double t0 = h * static_cast<double>(j);
    if (e.speed_u >= 0.0) {
      out.speed = e.speed;
      out.speed_t = t0 + h * e.speed_u;
    }
    if (e.accel_u >= 0.0) {
      out.accel = e.accel;
      out.accel_t = t0 + h * e.accel_u;
    }
    p0 = p1, v0 = v1, a0 = a1;
  }
  return out;
}

std::size_t fewest_samples_per_knot_span(int knots, std::span<const double> t) {
  if (knots < 2 || t.empty()) return 0;
  const double duration = t.back();
  const double tol = 1e-9 * std::abs(duration);  // a sample on a knot counts on both of its intervals
  std::size_t fewest = t.size();
  for (int j = 0; j + 1 < knots; ++j) {
    const double a = duration * j / (knots - 1), b = duration * (j + 1) / (knots - 1);
    const auto lo = std::lower_bound(t.begin(), t.end(), a - tol);
    const auto hi = std::upper_bound(t.begin(), t.end(), b + tol);
    fewest = std::min(fewest, static_cast<std::size_t>(hi - lo));
  }
  return fewest;
}

int most_axis_knots(std::span<const double> t) {
  for (int k = kMaxAxisKnots; k >= kMinAxisKnots; --k)
    if (fewest_samples_per_knot_span(k, t) >= kMinSamplesPerKnotSpan) return k;
  return kMinAxisKnots - 1;
}

bool nested_axis_bases(int from_knots, int to_knots) {
  return from_knots >= 2 && to_knots >= from_knots && (to_knots - 1) % (from_knots - 1) == 0;
}

std::vector<double> lift_axis_values(const AxisPathBasis& from, std::span<const double> values, const AxisPathBasis& to,
                                     double lower, double upper) {
  if (values.size() != static_cast<std::size_t>(from.knots()))
    throw std::invalid_argument("axis path: expected " + std::to_string(from.knots()) + " control values, got " +
                                std::to_string(values.size()));
  const int k = to.knots();
  const int points = 16 * (k - 1) + 1;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(points, k);
  Eigen::VectorXd b(points);
  std::array<std::array<double, kMaxAxisKnots>, 3> w;
  for (int r = 0; r < points; ++r) {
    const double t = to.duration() * static_cast<double>(r) / static_cast<double>(points - 1);
    int count = 0;
    const int first = to.weights(t, w, count);
    for (int j = first; j < first + count; ++j) A(r, j) = w[0][static_cast<std::size_t>(j)];
    b(r) = from.evaluate(values, t).s;
  }
  const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
  std::vector<double> out(static_cast<std::size_t>(k));
  for (int j = 0; j < k; ++j) out[static_cast<std::size_t>(j)] = std::clamp(x(j), lower, upper);
  return out;
}

}  // namespace pkmx
