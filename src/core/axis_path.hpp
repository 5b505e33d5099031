#pragma once
/// @file axis_path.hpp
/// Axis paths for online redundancy: each active linear axis follows s_i(t) over [0, T], a
/// clamped B-spline of degree 5 defined by `knots` free control values v_0 .. v_{k-1}.
///
/// The full control polygon repeats the first and the last value three times,
///   c = (v_0, v_0, v_0, v_1, ..., v_{k-2}, v_{k-1}, v_{k-1}, v_{k-1})   (k + 4 points),
/// on the clamped knot vector with k - 2 uniform interior knots (T j / (k - 1), j = 1 .. k - 2).
/// Consequences (docs/model.md):
///  - C^4 on (0, T) (simple interior knots of a degree-5 spline), so at least C^2;
///  - at rest at both ends: sdot = sddot = 0 at t = 0 and t = T (the first three control points
///    coincide, and so do the last three); s(0) = v_0, s(T) = v_{k-1} are free;
///  - inside [min v, max v] everywhere (convex hull), so control values inside the stroke keep
///    the path inside the stroke at every instant; constant values give a constant path.
/// Evaluation is allocation-free (fixed-size arrays, at most kMaxAxisKnots values).

#include <array>
#include <cstddef>
#include <span>
#include <vector>

namespace pkmx {

inline constexpr int kAxisPathDegree = 5;
inline constexpr int kMinAxisKnots = 2;
inline constexpr int kMaxAxisKnots = 64;

/// Position, velocity and acceleration of one axis at one instant (m, m/s, m/s^2).
struct AxisState {
  double s = 0.0, s_dot = 0.0, s_ddot = 0.0;
};

/// The basis of the paths with `knots` control values over [0, duration]: shared by every axis
/// and every candidate path of one trajectory.
class AxisPathBasis {
 public:
  /// Throws std::invalid_argument unless kMinAxisKnots <= knots <= kMaxAxisKnots and duration > 0.
  AxisPathBasis(int knots, double duration);

  int knots() const { return knots_; }
  double duration() const { return duration_; }
  /// The full clamped knot vector (seconds): knots() + 4 + kAxisPathDegree + 1 values.
  std::span<const double> knot_vector() const {
    return {knot_vector_.data(), static_cast<std::size_t>(n_control_ + kAxisPathDegree + 1)};
  }

  /// Weights of the free control values at time t (clamped to [0, T]) for the value, the first
  /// and the second time derivative: s^(d)(t) = sum_j w[d][j] v_j. Only the entries
  /// [first, first + count) are non-zero; returns first and writes count. Allocation-free.
  int weights(double t, std::array<std::array<double, kMaxAxisKnots>, 3>& w, int& count) const;

  /// s, sdot, sddot at t of the path with control values `values` (size knots()).
  AxisState evaluate(std::span<const double> values, double t) const;

 private:
  int knots_ = 0;
  double duration_ = 0.0;
  std::array<double, kMaxAxisKnots + 4 + kAxisPathDegree + 1> knot_vector_{};  ///< clamped, length n + p + 1
  int n_control_ = 0;  ///< k + 4
};

/// The basis sampled at a trajectory's times, for evaluating many candidate paths quickly:
/// s^(d)(t_m) = sum_j weight(m, d, j) v_j. Built once per trajectory (allocates), used
/// allocation-free.
class AxisPathTable {
 public:
  AxisPathTable() = default;
  AxisPathTable(const AxisPathBasis& basis, std::span<const double> times);

  std::size_t samples() const { return samples_; }
  int knots() const { return knots_; }
  /// The weights of derivative d (0, 1, 2) at sample m: knots() values, non-zero only in
  /// [first(m), first(m) + count(m)). ds^(d)(t_m)/dv_j = weights(m, d)[j].
  const double* weights(std::size_t m, int d) const {
    return &weights_[(m * 3 + static_cast<std::size_t>(d)) * static_cast<std::size_t>(knots_)];
  }
  int first(std::size_t m) const { return first_[m]; }
  int count(std::size_t m) const { return count_[m]; }
  /// The state at sample m of the path with control values `values`. Written relative to the
  /// first non-zero weight's value (the weights of the value sum to 1, of the derivatives to
  /// 0): equal control values give exactly that value and exactly zero rates.
  AxisState at(std::size_t m, std::span<const double> values) const {
    const std::size_t k = static_cast<std::size_t>(knots_);
    const double* w = &weights_[m * 3 * k];
    const int first = first_[m];
    const int last = first + count_[m];
    const double ref = values[static_cast<std::size_t>(first)];
    AxisState out;
    for (int j = first + 1; j < last; ++j) {
      const double v = values[static_cast<std::size_t>(j)] - ref;
      out.s += w[static_cast<std::size_t>(j)] * v;
      out.s_dot += w[k + static_cast<std::size_t>(j)] * v;
      out.s_ddot += w[2 * k + static_cast<std::size_t>(j)] * v;
    }
    out.s += ref;
    return out;
  }

  /// at(m) for the samples m0 .. m0 + count - 1 (count <= kMaxBlock), bit for bit, with the
  /// samples side by side instead of one chain of dependent additions per sample: each sample
  /// adds its terms in at()'s order, and the terms outside its support (its own first value's
  /// included) are exact zeros, w = 0 or v - ref = 0, added to a sum that starts at +0 and so is
  /// never -0. Requires finite values (all_finite): an infinite value would give 0 * inf.
  void at_block(std::size_t m0, std::size_t count, std::span<const double> values, double* s, double* s_dot,
                double* s_ddot) const;
  static constexpr std::size_t kMaxBlock = 64;

  /// The largest |sdot| and |sddot| of a path over the whole motion, between the samples too,
  /// and the times where they are reached.
  struct Extremes {
    double speed = 0.0, accel = 0.0;
    double speed_t = -1.0, accel_t = -1.0;  ///< -1: no time beats the floor given
  };
  /// Extremes of the path with `values` in continuous time: on each knot interval the path is
  /// the quintic fixed by its states at the two knots (Hermite form); an interval whose
  /// Bernstein bound of |sdot| or |sddot| stays at or below the floor (the samples' maxima) is
  /// passed over, the others searched exactly (the roots of the next derivative: closed form
  /// for the cubic's, bisection on the quartic's monotone pieces). Allocation-free.
  Extremes continuous_extremes(std::span<const double> values, double speed_floor, double accel_floor) const;

 private:
  std::size_t samples_ = 0;
  int knots_ = 0;
  double interval_ = 0.0;  ///< the knot interval, s
  /// s, h sdot, h^2 sddot at knot j (h the knot interval) of the path with `values`.
  void knot_state(std::size_t j, std::span<const double> values, double& p, double& v, double& a) const;
  std::vector<double> knot_weights_;  ///< [knot][derivative][value]: the states at the knots
  std::vector<int> knot_first_, knot_count_;
  std::vector<double> weights_;  ///< [sample][derivative][knot]
  std::vector<double> weights_by_sample_;  ///< the same as [derivative][knot][sample], for at_block
  std::vector<int> first_, count_;
};

/// The fewest trajectory samples (times `t`, sorted, on [0, t.back()] like the basis) on one
/// closed knot interval of the paths with `knots` control values. The paths are judged at the
/// samples only: an interval with fewer than kMinSamplesPerKnotSpan (the degree + 1 that fix
/// its polynomial) leaves a path that moves between its samples unseen.
std::size_t fewest_samples_per_knot_span(int knots, std::span<const double> t);
inline constexpr std::size_t kMinSamplesPerKnotSpan = kAxisPathDegree + 1;
/// The most control values (kMinAxisKnots..kMaxAxisKnots) whose knot intervals each hold
/// kMinSamplesPerKnotSpan samples of `t`; kMinAxisKnots - 1 when none do.
int most_axis_knots(std::span<const double> t);

/// True when every path on `from`'s basis is a path on `to`'s (the same duration): `to`'s
/// uniform interior knots include `from`'s, i.e. (to - 1) is a multiple of (from - 1). Refining k
/// to 2k - 1 values halves every knot interval and is always nested.
bool nested_axis_bases(int from_knots, int to_knots);

/// The control values on `to` of the path with `values` on `from` (same duration): exact to
/// rounding when the bases are nested (knot insertion keeps the path), otherwise the
/// least-squares fit of the positions at 16 points per knot interval, clamped to
/// [lower, upper] (the convex hull of nested values stays inside any interval holding the old
/// values, so the clamp only acts on a fit). Allocates.
std::vector<double> lift_axis_values(const AxisPathBasis& from, std::span<const double> values, const AxisPathBasis& to,
                                     double lower, double upper);

}  // namespace pkmx
