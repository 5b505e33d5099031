/// @file test_axis_path.cpp
/// Axis paths (clamped degree-5 B-splines with rest ends): end conditions, derivatives against
/// finite differences, C2 continuity across the interior knots, constant values give a constant
/// path, the convex-hull bound (stroke at every sample), the sampled table against direct
/// evaluation, the table's blocks (SIMD lanes across the samples) bit for bit against its
/// per-sample route, and an independent evaluation by the Cox-de Boor recursion.

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <hwy/targets.h>

#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include "core/axis_path.hpp"

namespace pkmx {
namespace {

/// Independent reference: Cox-de Boor recursion on the full control polygon, value only.
double cox_de_boor(const std::vector<double>& U, int i, int p, double t) {
  if (p == 0) return (U[static_cast<std::size_t>(i)] <= t && t < U[static_cast<std::size_t>(i + 1)]) ? 1.0 : 0.0;
  double out = 0.0;
  const double d1 = U[static_cast<std::size_t>(i + p)] - U[static_cast<std::size_t>(i)];
  const double d2 = U[static_cast<std::size_t>(i + p + 1)] - U[static_cast<std::size_t>(i + 1)];
  if (d1 > 0) out += (t - U[static_cast<std::size_t>(i)]) / d1 * cox_de_boor(U, i, p - 1, t);
  if (d2 > 0) out += (U[static_cast<std::size_t>(i + p + 1)] - t) / d2 * cox_de_boor(U, i + 1, p - 1, t);
  return out;
}

double reference_value(const std::vector<double>& v, double T, double t) {
  const int k = static_cast<int>(v.size());
  std::vector<double> c = {v[0], v[0]};
  c.insert(c.end(), v.begin(), v.end());
  c.push_back(v.back());
  c.push_back(v.back());
  std::vector<double> U(6, 0.0);
  for (int j = 1; j <= k - 2; ++j) U.push_back(T * j / (k - 1));
  for (int j = 0; j < 6; ++j) U.push_back(T);
  double s = 0.0;
  for (std::size_t i = 0; i < c.size(); ++i) s += c[i] * cox_de_boor(U, static_cast<int>(i), 5, t);
  return s;
}

const std::vector<double> kValues = {0.10, -0.20, 0.35, -0.05, 0.25, -0.30};
constexpr double kT = 0.85;

TEST(AxisPath, MatchesCoxDeBoor) {
  const AxisPathBasis b(6, kT);
  for (int m = 0; m < 50; ++m) {
    const double t = kT * m / 50.0;
    EXPECT_NEAR(b.evaluate(kValues, t).s, reference_value(kValues, kT, t), 1e-14) << t;
  }
}

TEST(AxisPath, AtRestAtBothEndsWithFreePositions) {
  for (int k = kMinAxisKnots; k <= 9; ++k) {
    std::vector<double> v(static_cast<std::size_t>(k));
    for (int j = 0; j < k; ++j) v[static_cast<std::size_t>(j)] = 0.3 * std::sin(1.7 * j + 0.4);
    const AxisPathBasis b(k, kT);
    const AxisState a = b.evaluate(v, 0.0), z = b.evaluate(v, kT);
    EXPECT_NEAR(a.s, v.front(), 1e-15);
    EXPECT_NEAR(z.s, v.back(), 1e-15);
    EXPECT_NEAR(a.s_dot, 0.0, 1e-12);
    EXPECT_NEAR(a.s_ddot, 0.0, 1e-10);
    EXPECT_NEAR(z.s_dot, 0.0, 1e-12);
    EXPECT_NEAR(z.s_ddot, 0.0, 1e-10);
  }
}

TEST(AxisPath, DerivativesMatchFiniteDifferences) {
  const AxisPathBasis b(6, kT);
  const double h = 1e-4;
  for (int m = 1; m < 40; ++m) {
    const double t = kT * m / 40.0 + 0.00123;
    const AxisState x = b.evaluate(kValues, t);
    const double sm = b.evaluate(kValues, t - h).s, sp = b.evaluate(kValues, t + h).s;
    const AxisState xm = b.evaluate(kValues, t - h), xp = b.evaluate(kValues, t + h);
    EXPECT_NEAR(x.s_dot, (sp - sm) / (2 * h), 1e-5 * (1 + std::abs(x.s_dot))) << t;
    EXPECT_NEAR(x.s_ddot, (xp.s_dot - xm.s_dot) / (2 * h), 1e-4 * (1 + std::abs(x.s_ddot))) << t;
  }
}

TEST(AxisPath, SecondDerivativeContinuousAcrossKnots) {
  const int k = 6;
  const AxisPathBasis b(k, kT);
  for (int j = 1; j <= k - 2; ++j) {
    const double knot = kT * j / (k - 1);
    const double e = 1e-11;  // the jumps allowed below exceed 2 e times the next derivative
    const AxisState l = b.evaluate(kValues, knot - e), r = b.evaluate(kValues, knot + e);
    EXPECT_NEAR(l.s, r.s, 1e-9);
    EXPECT_NEAR(l.s_dot, r.s_dot, 1e-7);
    EXPECT_NEAR(l.s_ddot, r.s_ddot, 1e-5);
    // The acceleration is not trivially zero there (the test would pass for any path otherwise).
    EXPECT_GT(std::abs(l.s_ddot), 1e-3);
  }
}

TEST(AxisPath, ConstantValuesGiveExactlyAConstantPath) {
  const std::vector<double> v(6, 0.123);
  const AxisPathBasis b(6, kT);
  std::vector<double> times;
  for (int m = 0; m <= 100; ++m) times.push_back(kT * m / 100.0);
  const AxisPathTable table(b, times);
  for (std::size_t m = 0; m < times.size(); ++m) {
    const AxisState x = table.at(m, v);
    EXPECT_EQ(x.s, 0.123);
    EXPECT_EQ(x.s_dot, 0.0);
    EXPECT_EQ(x.s_ddot, 0.0);
  }
}

TEST(AxisPath, TableEqualsDirectEvaluationAndStaysInTheHull) {
  const AxisPathBasis b(6, kT);
  std::vector<double> times;
  for (int m = 0; m <= 851; ++m) times.push_back(kT * m / 851.0);
  const AxisPathTable table(b, times);
  ASSERT_EQ(table.samples(), times.size());
  for (std::size_t m = 0; m < times.size(); ++m) {
    const AxisState x = table.at(m, kValues), y = b.evaluate(kValues, times[m]);
    EXPECT_NEAR(x.s, y.s, 1e-15);
    EXPECT_NEAR(x.s_dot, y.s_dot, 1e-12);
    EXPECT_NEAR(x.s_ddot, y.s_ddot, 1e-10);
    EXPECT_GE(x.s, -0.30 - 1e-15);
    EXPECT_LE(x.s, 0.35 + 1e-15);
  }
}

TEST(AxisPath, RefinementKeepsThePathExactly) {
  // k -> 2k - 1 values (every knot interval halved) and k -> 3k - 2 are nested: the lifted
  // values give the same s, sdot, sddot everywhere, stay inside the old values' hull, and keep
  // the triple end points (at rest at both ends).
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  for (const int k : {4, 6, 8, 12, 21}) {
    for (const int to : {2 * k - 1, 3 * k - 2}) {
      if (to > kMaxAxisKnots) continue;
      ASSERT_TRUE(nested_axis_bases(k, to));
      std::vector<double> v(static_cast<std::size_t>(k));
      for (double& x : v) x = u(rng);
      const AxisPathBasis from(k, kT), fine(to, kT);
      const std::vector<double> w = lift_axis_values(from, v, fine, -0.5, 0.5);
      ASSERT_EQ(w.size(), static_cast<std::size_t>(to));
      const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
      for (const double x : w) {
        EXPECT_GE(x, *lo - 1e-12);
        EXPECT_LE(x, *hi + 1e-12);
      }
      for (int m = 0; m <= 997; ++m) {
        const double t = kT * m / 997.0;
        const AxisState a = from.evaluate(v, t), b = fine.evaluate(w, t);
        EXPECT_NEAR(a.s, b.s, 1e-12) << k << " -> " << to << " at t = " << t;
        EXPECT_NEAR(a.s_dot, b.s_dot, 1e-9);
        EXPECT_NEAR(a.s_ddot, b.s_ddot, 1e-7);
      }
    }
  }
  EXPECT_FALSE(nested_axis_bases(6, 12));
  EXPECT_TRUE(nested_axis_bases(6, 11));
}

TEST(AxisPath, LiftToANonNestedBasisIsTheClosestPath) {
  // 6 -> 12 is not nested: the fit is close but not exact, and inside the bounds given.
  const AxisPathBasis from(6, kT), to(12, kT);
  const std::vector<double> w = lift_axis_values(from, kValues, to, -0.3, 0.35);
  double worst = 0.0;
  for (int m = 0; m <= 500; ++m) {
    const double t = kT * m / 500.0;
    worst = std::max(worst, std::abs(from.evaluate(kValues, t).s - to.evaluate(w, t).s));
  }
  EXPECT_LT(worst, 5e-3);
  for (const double x : w) {
    EXPECT_GE(x, -0.3);
    EXPECT_LE(x, 0.35);
  }
}

// at_block gives at()'s bits for every block position and length, on every Highway target
// (its sums run in the pose kernel's lanes), for random control values and knot counts.
TEST(AxisPath, BlocksGiveThePerSampleBits) {
  const auto same = [](double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    hwy::SetSupportedTargetsForTest(target);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-0.2, 0.2);
    for (int knots = kMinAxisKnots; knots <= kMaxAxisKnots; knots += 3) {
      const AxisPathBasis b(knots, kT);
      std::vector<double> times;
      for (int m = 0; m <= 300; ++m) times.push_back(kT * m / 300.0);
      const AxisPathTable table(b, times);
      std::vector<double> v(static_cast<std::size_t>(knots));
      for (double& x : v) x = u(rng);
      if (knots % 2 == 0) v[1] = v[0];  // equal neighbours: zero differences inside the support
      double s[AxisPathTable::kMaxBlock], sd[AxisPathTable::kMaxBlock], sdd[AxisPathTable::kMaxBlock];
      for (std::size_t m0 = 0; m0 < times.size();) {
        const std::size_t count = std::min<std::size_t>(1 + (m0 * 7) % AxisPathTable::kMaxBlock, times.size() - m0);
        table.at_block(m0, count, v, s, sd, sdd);
        for (std::size_t j = 0; j < count; ++j) {
          const AxisState a = table.at(m0 + j, v);
          ASSERT_TRUE(same(s[j], a.s) && same(sd[j], a.s_dot) && same(sdd[j], a.s_ddot))
              << hwy::TargetName(target) << " knots " << knots << " sample " << m0 + j;
        }
        m0 += count;
      }
    }
  }
  hwy::SetSupportedTargetsForTest(0);
}

TEST(AxisPath, RejectsBadArguments) {
  EXPECT_THROW(AxisPathBasis(1, 1.0), std::invalid_argument);
  EXPECT_THROW(AxisPathBasis(kMaxAxisKnots + 1, 1.0), std::invalid_argument);
  EXPECT_THROW(AxisPathBasis(6, 0.0), std::invalid_argument);
}

// The samples a knot interval holds, against counts by hand: a uniform line of N samples gives
// each of the k - 1 intervals (N - 1) / (k - 1) steps, so 6 samples on every interval from
// 5 steps on; a gap in the samples empties the intervals it spans whatever N.
TEST(AxisPath, SamplesPerKnotIntervalCountTheSamplesTheIntervalsHold) {
  auto uniform = [](std::size_t n, double duration) {
    std::vector<double> t(n);
    for (std::size_t k = 0; k < n; ++k) t[k] = duration * static_cast<double>(k) / static_cast<double>(n - 1);
    return t;
  };
  // 61 samples, 10 intervals of 6 steps: 7 samples on each closed interval (its two knots).
  EXPECT_EQ(fewest_samples_per_knot_span(11, uniform(61, 0.85)), 7U);
  // 51 samples, 10 intervals of 5 steps: 6 on each.
  EXPECT_EQ(fewest_samples_per_knot_span(11, uniform(51, 0.85)), 6U);
  // 50 samples, 10 intervals of 4.9 steps: some hold 5 only.
  EXPECT_EQ(fewest_samples_per_knot_span(11, uniform(50, 0.85)), 5U);
  // The most control values: the largest k whose intervals keep 6 samples.
  for (const std::size_t n : {20UL, 51UL, 92UL, 851UL, 2001UL}) {
    const std::vector<double> t = uniform(n, 1.3);
    const int most = most_axis_knots(t);
    if (most >= kMinAxisKnots) EXPECT_GE(fewest_samples_per_knot_span(most, t), kMinSamplesPerKnotSpan) << n;
    if (most < kMaxAxisKnots) EXPECT_LT(fewest_samples_per_knot_span(most + 1, t), kMinSamplesPerKnotSpan) << n;
  }
  EXPECT_EQ(most_axis_knots(uniform(92, 0.9)), 16);   // 91 steps: 15 intervals of 6.07
  EXPECT_EQ(most_axis_knots(uniform(851, 0.85)), 64);  // the paper's line at 1 kHz: every count
  EXPECT_EQ(most_axis_knots(uniform(5, 0.85)), kMinAxisKnots - 1);
  // A gap: a dense trajectory with nothing in [0.4, 0.6] of 1 s.
  std::vector<double> gap;
  for (const double x : uniform(1001, 1.0))
    if (x < 0.4 || x > 0.6) gap.push_back(x);
  EXPECT_GE(fewest_samples_per_knot_span(4, gap), 6U);   // intervals of 1/3 s: each still holds samples
  EXPECT_EQ(fewest_samples_per_knot_span(12, gap), 0U);  // 1/11 s intervals inside the gap hold none
}

// The extremes between the samples, against a dense evaluation by the basis (200,001 times):
// the value found is the densest sample's maximum to within its spacing's error, never below
// it, and the time found gives it back; with the samples' maxima as floors it finds what lies
// above them, and nothing when a floor is above every value.
TEST(AxisPath, ContinuousExtremesMatchADenseEvaluation) {
  std::mt19937_64 rng(20261225);
  std::uniform_real_distribution<double> value(-0.5, 0.5);
  for (const int knots : {4, 7, 12, 25, 49, 64}) {
    const double duration = 0.85;
    const AxisPathBasis basis(knots, duration);
    std::vector<double> coarse(86);
    for (std::size_t m = 0; m < coarse.size(); ++m) coarse[m] = duration * static_cast<double>(m) / 85.0;
    const AxisPathTable table(basis, coarse);
    for (int trial = 0; trial < 5; ++trial) {
      std::vector<double> v(static_cast<std::size_t>(knots));
      for (double& x : v) x = value(rng);
      double speed = 0.0, accel = 0.0;
      constexpr int kDense = 200000;
      for (int i = 0; i <= kDense; ++i) {
        const AxisState a = basis.evaluate(v, duration * i / kDense);
        speed = std::max(speed, std::abs(a.s_dot));
        accel = std::max(accel, std::abs(a.s_ddot));
      }
      const AxisPathTable::Extremes e = table.continuous_extremes(v, 0.0, 0.0);
      EXPECT_GE(e.speed, speed * (1.0 - 1e-12)) << knots;
      EXPECT_LE(e.speed, speed * (1.0 + 1e-6)) << knots;
      EXPECT_GE(e.accel, accel * (1.0 - 1e-12)) << knots;
      EXPECT_LE(e.accel, accel * (1.0 + 1e-6)) << knots;
      ASSERT_GE(e.speed_t, 0.0);
      ASSERT_GE(e.accel_t, 0.0);
      EXPECT_NEAR(std::abs(basis.evaluate(v, e.speed_t).s_dot), e.speed, 1e-9 * e.speed);
      EXPECT_NEAR(std::abs(basis.evaluate(v, e.accel_t).s_ddot), e.accel, 1e-9 * e.accel);
      // The samples' maxima as floors: the coarse samples miss the peak, the search finds it.
      double s_speed = 0.0, s_accel = 0.0;
      for (std::size_t m = 0; m < coarse.size(); ++m) {
        const AxisState a = table.at(m, v);
        s_speed = std::max(s_speed, std::abs(a.s_dot));
        s_accel = std::max(s_accel, std::abs(a.s_ddot));
      }
      const AxisPathTable::Extremes f = table.continuous_extremes(v, s_speed, s_accel);
      EXPECT_DOUBLE_EQ(f.speed, std::max(e.speed, s_speed));
      EXPECT_DOUBLE_EQ(f.accel, std::max(e.accel, s_accel));
      const AxisPathTable::Extremes none = table.continuous_extremes(v, 2.0 * speed, 2.0 * accel);
      EXPECT_EQ(none.speed_t, -1.0);
      EXPECT_EQ(none.accel_t, -1.0);
      EXPECT_EQ(none.speed, 2.0 * speed);
    }
  }
  // A constant path: no motion anywhere.
  const AxisPathBasis basis(12, 1.0);
  const AxisPathTable table(basis, std::vector<double>{0.0, 0.5, 1.0});
  const AxisPathTable::Extremes c = table.continuous_extremes(std::vector<double>(12, 0.3), 0.0, 0.0);
  EXPECT_LE(c.speed, 1e-12);
  EXPECT_LE(c.accel, 1e-12);
}

}  // namespace
}  // namespace pkmx
