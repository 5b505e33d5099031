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
