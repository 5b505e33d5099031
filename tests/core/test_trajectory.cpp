#include "core/trajectory.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace pkmx {
namespace {

namespace fs = std::filesystem;
constexpr double pi = std::numbers::pi;

struct ProfileCase {
  Profile profile;
  double ramp;
  std::string label;
};

std::vector<ProfileCase> all_profiles() {
  return {{Profile::quintic, 0.125, "quintic"},
          {Profile::cycloidal, 0.125, "cycloidal"},
          {Profile::trapezoidal, 0.05, "trapezoidal_r005"},
          {Profile::trapezoidal, 0.125, "trapezoidal_r0125"},
          {Profile::trapezoidal, 0.2, "trapezoidal_r02"},
          {Profile::trapezoidal, 0.25, "trapezoidal_r025"}};
}

// Points where the trapezoidal jerk jumps; finite differences across them are not smooth.
std::vector<double> breakpoints(const ProfileCase& c) {
  if (c.profile != Profile::trapezoidal) return {};
  return {c.ramp, 0.5 - c.ramp, 0.5, 0.5 + c.ramp, 1.0 - c.ramp};
}

class ProfileTest : public ::testing::TestWithParam<ProfileCase> {};

TEST_P(ProfileTest, BoundaryConditions) {
  const TimeScaling ts(GetParam().profile, GetParam().ramp);
  EXPECT_EQ(ts.profile(), GetParam().profile);
  EXPECT_NEAR(ts.s(0.0), 0.0, 1e-15);
  EXPECT_NEAR(ts.s(1.0), 1.0, 1e-15);
  EXPECT_NEAR(ts.ds(0.0), 0.0, 1e-15);
  EXPECT_NEAR(ts.ds(1.0), 0.0, 1e-15);
  // Limits from inside, not just the clamped end values.
  EXPECT_NEAR(ts.s(1e-9), 0.0, 1e-12);
  EXPECT_NEAR(ts.s(1.0 - 1e-9), 1.0, 1e-12);
  EXPECT_NEAR(ts.ds(1e-9), 0.0, 1e-7);
  EXPECT_NEAR(ts.ds(1.0 - 1e-9), 0.0, 1e-7);
  // Rest-to-rest symmetric profiles: half way at half time.
  EXPECT_NEAR(ts.s(0.5), 0.5, 1e-14);
}

TEST_P(ProfileTest, DerivativesMatchFiniteDifferences) {
  const TimeScaling ts(GetParam().profile, GetParam().ramp);
  const auto bps = breakpoints(GetParam());
  constexpr double h = 1e-6;
  int checked = 0;
  for (int i = 1; i < 1000; ++i) {
    const double tau = i / 1000.0 + 1.234e-5;  // off the round numbers that hit breakpoints
    if (std::any_of(bps.begin(), bps.end(), [&](double b) { return std::abs(tau - b) < 4 * h; })) {
      continue;
    }
    // Truncation h^2/6 |s'''| ~ 1e-10 and rounding eps/h ~ 1e-10 bound both differences.
    const double fd1 = (ts.s(tau + h) - ts.s(tau - h)) / (2 * h);
    const double fd2 = (ts.ds(tau + h) - ts.ds(tau - h)) / (2 * h);
    EXPECT_NEAR(ts.ds(tau), fd1, 1e-8) << "tau = " << tau;
    EXPECT_NEAR(ts.dds(tau), fd2, 1e-7) << "tau = " << tau;
    ++checked;
  }
  EXPECT_GT(checked, 950);
}

TEST_P(ProfileTest, PeakMatchesDenseScan) {
  const TimeScaling ts(GetParam().profile, GetParam().ramp);
  double scan = 0.0;
  constexpr int n = 200000;
  for (int i = 0; i <= n; ++i) scan = std::max(scan, std::abs(ts.dds(static_cast<double>(i) / n)));
  EXPECT_LE(scan, ts.peak_dds() * (1 + 1e-12));
  // Grid spacing 5e-6 near a smooth maximum loses at most ~1e-9 relative.
  EXPECT_GE(scan, ts.peak_dds() * (1 - 1e-8));
}

TEST_P(ProfileTest, AccelerationIsAntisymmetric) {
  const TimeScaling ts(GetParam().profile, GetParam().ramp);
  for (int i = 0; i <= 100; ++i) {
    const double tau = i / 100.0;
    EXPECT_NEAR(ts.dds(1.0 - tau), -ts.dds(tau), 1e-12) << tau;
    EXPECT_NEAR(ts.ds(1.0 - tau), ts.ds(tau), 1e-12) << tau;
    EXPECT_NEAR(ts.s(1.0 - tau), 1.0 - ts.s(tau), 1e-12) << tau;
  }
}

INSTANTIATE_TEST_SUITE_P(AllProfiles, ProfileTest, ::testing::ValuesIn(all_profiles()),
                         [](const ::testing::TestParamInfo<ProfileCase>& param_info) {
                           return param_info.param.label;
                         });

TEST(TimeScaling, KnownPeaks) {
  EXPECT_DOUBLE_EQ(TimeScaling(Profile::quintic).peak_dds(), 10.0 / std::sqrt(3.0));
  EXPECT_DOUBLE_EQ(TimeScaling(Profile::cycloidal).peak_dds(), 2 * pi);
  // Quintic peak acceleration sits at tau = (1 - 1/sqrt 3) / 2.
  const TimeScaling q(Profile::quintic);
  EXPECT_NEAR(q.dds((1 - 1 / std::sqrt(3.0)) / 2), 10.0 / std::sqrt(3.0), 1e-12);
  // Quintic closed form, written out independently.
  for (double t : {0.1, 0.3, 0.77}) {
    EXPECT_NEAR(q.s(t), 10 * std::pow(t, 3) - 15 * std::pow(t, 4) + 6 * std::pow(t, 5), 1e-14);
  }
  const TimeScaling c(Profile::cycloidal);
  for (double t : {0.1, 0.3, 0.77}) {
    EXPECT_NEAR(c.s(t), t - std::sin(2 * pi * t) / (2 * pi), 1e-14);
  }
}

// The trapezoid's plateau level comes from a closed form; here it is re-derived by integrating
// the unit-plateau acceleration shape twice (trapezoid rule) and normalising so s(1) = 1.
TEST(TimeScaling, TrapezoidalMatchesNumericalIntegration) {
  for (double r : {0.025, 0.05, 0.1, 0.125, 0.2, 0.25}) {
    auto shape = [r](double tau) {  // unit plateau, straight from the definition
      const double x = tau <= 0.5 ? tau : 1.0 - tau;
      const double sign = tau <= 0.5 ? 1.0 : -1.0;
      double g;
      if (x <= r) g = x / r;
      else if (x <= 0.5 - r) g = 1.0;
      else g = (0.5 - x) / r;
      return sign * g;
    };
    constexpr int n = 40000;  // puts every breakpoint of these ramps on the grid
    const double h = 1.0 / n;
    std::vector<double> vel(n + 1, 0.0), pos(n + 1, 0.0);
    for (int i = 1; i <= n; ++i) {
      vel[i] = vel[i - 1] + 0.5 * h * (shape((i - 1) * h) + shape(i * h));
      pos[i] = pos[i - 1] + 0.5 * h * (vel[i - 1] + vel[i]);
    }
    const double plateau = 1.0 / pos[n];
    const TimeScaling ts(Profile::trapezoidal, r);
    EXPECT_NEAR(ts.peak_dds(), plateau, 1e-8 * plateau) << "ramp " << r;
    EXPECT_NEAR(ts.s(1.0), 1.0, 1e-15);
    for (int i = 0; i <= n; i += 997) {
      EXPECT_NEAR(ts.dds(i * h), plateau * shape(i * h), 1e-9) << "ramp " << r << " i " << i;
      EXPECT_NEAR(ts.ds(i * h), plateau * vel[i], 1e-9) << "ramp " << r << " i " << i;
      EXPECT_NEAR(ts.s(i * h), plateau * pos[i], 1e-9) << "ramp " << r << " i " << i;
    }
  }
}

TEST(TimeScaling, TrapezoidalRampQuarterIsTriangular) {
  const TimeScaling ts(Profile::trapezoidal, 0.25);
  // Triangle of height A over [0, 1/2] has area A/4 = peak velocity; s(1) = v/2 gives A = 8.
  EXPECT_NEAR(ts.peak_dds(), 8.0, 1e-14);
  for (int i = 0; i <= 100; ++i) {
    const double tau = i / 100.0;
    const double tri = tau <= 0.25 ? 32 * tau : tau <= 0.75 ? 32 * (0.5 - tau) : 32 * (tau - 1.0);
    EXPECT_NEAR(ts.dds(tau), tri, 1e-12) << tau;
  }
}

TEST(TimeScaling, TrapezoidalHasPlateau) {
  const TimeScaling ts(Profile::trapezoidal, 0.1);
  for (double tau : {0.1, 0.2, 0.3, 0.4}) EXPECT_DOUBLE_EQ(ts.dds(tau), ts.peak_dds());
  for (double tau : {0.6, 0.7, 0.8, 0.9}) EXPECT_DOUBLE_EQ(ts.dds(tau), -ts.peak_dds());
  EXPECT_LT(ts.dds(0.05), ts.peak_dds());
  EXPECT_NEAR(ts.dds(0.5), 0.0, 1e-12);
}

TEST(TimeScaling, RejectsBadRamp) {
  for (double r : {0.0, -0.1, 0.2500001, 0.5, std::nan("")}) {
    EXPECT_THROW(TimeScaling(Profile::trapezoidal, r), std::invalid_argument) << r;
  }
  EXPECT_NO_THROW(TimeScaling(Profile::trapezoidal, 0.25));
  EXPECT_NO_THROW(TimeScaling(Profile::trapezoidal, 1e-6));
  // The ramp means nothing to the other profiles.
  EXPECT_NO_THROW(TimeScaling(Profile::quintic, 0.0));
}

TEST(Profile, ParseAndPrint) {
  for (Profile p : {Profile::quintic, Profile::cycloidal, Profile::trapezoidal}) {
    EXPECT_EQ(parse_profile(to_string(p)), p);
  }
  EXPECT_EQ(to_string(Profile::quintic), "quintic");
  EXPECT_EQ(to_string(Profile::cycloidal), "cycloidal");
  EXPECT_EQ(to_string(Profile::trapezoidal), "trapezoidal");
  EXPECT_FALSE(parse_profile("Quintic"));
  EXPECT_FALSE(parse_profile("trapezoid"));
  EXPECT_FALSE(parse_profile(""));
}

// ---------------------------------------------------------------------------------------------
// segment_duration and sample_line

double max_linear_acc(const SampledTrajectory& tr) {
  double m = 0.0;
  for (const auto& a : tr.pddot) m = std::max(m, std::hypot(a.x(), a.y()));
  return m;
}
double max_angular_acc(const SampledTrajectory& tr) {
  double m = 0.0;
  for (const auto& a : tr.pddot) m = std::max(m, std::abs(a.z()));
  return m;
}

const SegmentTiming paper_timing{std::nullopt, 4.0, 5.2};

TEST(SegmentDuration, PaperPeaksQuinticAtKnownPeakTime) {
  const TimeScaling ts(Profile::quintic);
  const double tau_peak = (1 - 1 / std::sqrt(3.0)) / 2;
  // One move limited by translation, one by rotation.
  const std::array<std::pair<Pose, Pose>, 2> moves{
      {{Pose(0.0, 0.0, 0.0), Pose(0.3, -0.4, 0.1)}, {Pose(0.1, 0.1, -0.5), Pose(0.12, 0.1, 1.0)}}};
  for (const auto& [a, b] : moves) {
    const double T = segment_duration(a, b, ts, paper_timing);
    const Pose d = b - a;
    const double lin = std::abs(ts.dds(tau_peak)) / (T * T) * std::hypot(d.x(), d.y());
    const double ang = std::abs(ts.dds(tau_peak)) / (T * T) * std::abs(d.z());
    EXPECT_LE(lin, 4.0 * (1 + 1e-12));
    EXPECT_LE(ang, 5.2 * (1 + 1e-12));
    EXPECT_TRUE(std::abs(lin - 4.0) <= 4e-9 || std::abs(ang - 5.2) <= 5.2e-9) << lin << " " << ang;
  }
  // First move: |d| = 0.5 -> T = sqrt(peak * 0.5 / 4).
  EXPECT_NEAR(segment_duration(moves[0].first, moves[0].second, ts, paper_timing),
              std::sqrt(10 / std::sqrt(3.0) * 0.5 / 4.0), 1e-15);
}

// Sampled check: the trapezoid's plateau means the bound is attained at grid samples exactly.
TEST(SegmentDuration, PaperPeaksSampledAllProfiles) {
  const Pose a(0.0, 0.0, 0.0);
  const std::array<Pose, 2> ends{Pose(0.3, -0.4, 0.1), Pose(0.02, 0.0, 1.5)};
  for (const auto& c : all_profiles()) {
    const TimeScaling ts(c.profile, c.ramp);
    for (const Pose& b : ends) {
      const double rate = 20000.0;
      const auto tr = sample_line(a, b, ts, paper_timing, rate);
      const double lin = max_linear_acc(tr);
      const double ang = max_angular_acc(tr);
      EXPECT_LE(lin, 4.0 * (1 + 1e-12)) << c.label;
      EXPECT_LE(ang, 5.2 * (1 + 1e-12)) << c.label;
      // Dense grid: smooth maxima are reached to O(dt^2), a plateau exactly, and the triangle's
      // corner to O(dt): slope 4 / (1/4) in tau, grid step 1 / (rate T) in tau.
      const double tol = c.profile != Profile::trapezoidal ? 1e-5
                         : c.ramp < 0.25                   ? 1e-9
                                                           : 4.0 / (0.25 * rate * tr.duration());
      EXPECT_TRUE(lin >= 4.0 * (1 - tol) || ang >= 5.2 * (1 - tol)) << c.label;
    }
  }
}

TEST(SegmentDuration, DurationRulesAndErrors) {
  const TimeScaling ts(Profile::cycloidal);
  const Pose a(0, 0, 0), b(1, 0, 0);
  EXPECT_DOUBLE_EQ(segment_duration(a, b, ts, {2.5, std::nullopt, std::nullopt}), 2.5);
  EXPECT_DOUBLE_EQ(segment_duration(a, a, ts, {2.5, std::nullopt, std::nullopt}), 2.5);
  EXPECT_DOUBLE_EQ(segment_duration(a, b, ts, {2.5, 1.0, 1.0}), 2.5);  // duration wins
  // Linear only: T = sqrt(2 pi * 1 / 2).
  EXPECT_NEAR(segment_duration(a, b, ts, {std::nullopt, 2.0, std::nullopt}), std::sqrt(pi),
              1e-15);
  // Linear peak with no translation but a rotation: angular peak decides.
  EXPECT_NEAR(segment_duration(a, Pose(0, 0, -2), ts, {std::nullopt, 2.0, 4.0}), std::sqrt(pi),
              1e-15);

  using std::nullopt;
  EXPECT_THROW(segment_duration(a, b, ts, {nullopt, nullopt, nullopt}), std::invalid_argument);
  EXPECT_THROW(segment_duration(a, a, ts, {nullopt, 4.0, 5.2}), std::invalid_argument);
  EXPECT_THROW(segment_duration(a, Pose(0, 0, 1), ts, {nullopt, 4.0, nullopt}),
               std::invalid_argument);
  EXPECT_THROW(segment_duration(a, b, ts, {nullopt, 0.0, nullopt}), std::invalid_argument);
  EXPECT_THROW(segment_duration(a, b, ts, {nullopt, 4.0, -1.0}), std::invalid_argument);
  EXPECT_THROW(segment_duration(a, b, ts, {0.0, nullopt, nullopt}), std::invalid_argument);
  EXPECT_THROW(segment_duration(a, b, ts, {-1.0, nullopt, nullopt}), std::invalid_argument);
}

TEST(SampleLine, SampleCountsAndTimes) {
  const TimeScaling ts(Profile::quintic);
  const Pose a(0, 0, 0), b(0.1, 0.2, 0.3);
  {
    const auto tr = sample_line(a, b, ts, {1.0005, std::nullopt, std::nullopt}, 1000.0);
    ASSERT_EQ(tr.size(), 1002u);
    for (std::size_t k = 0; k <= 1000; ++k) EXPECT_EQ(tr.t[k], static_cast<double>(k) / 1000.0);
    EXPECT_EQ(tr.t.back(), 1.0005);
    EXPECT_EQ(tr.duration(), 1.0005);
    EXPECT_TRUE(tr.name.empty());
    EXPECT_EQ(tr.p.size(), tr.size());
    EXPECT_EQ(tr.pdot.size(), tr.size());
    EXPECT_EQ(tr.pddot.size(), tr.size());
  }
  {
    const auto tr = sample_line(a, b, ts, {1.0, std::nullopt, std::nullopt}, 1000.0);
    ASSERT_EQ(tr.size(), 1001u);
    EXPECT_EQ(tr.t.back(), 1.0);
  }
  {
    // 0.1 + 0.2 is a hair above 0.3: 3 / 10 must still count as the end, not gain a twin.
    const double T = 0.1 + 0.2;
    const auto tr = sample_line(a, b, ts, {T, std::nullopt, std::nullopt}, 10.0);
    ASSERT_EQ(tr.size(), 4u);
    EXPECT_EQ(tr.t.back(), T);
  }
  {
    // A grid point a hair past the end still counts (0.7 * 3 rounds below 2.1).
    const double T = 0.7 * 3;
    const auto tr = sample_line(a, b, ts, {T, std::nullopt, std::nullopt}, 10.0);
    ASSERT_EQ(tr.size(), 22u);
    EXPECT_EQ(tr.t.back(), T);
  }
  {
    // Shorter than one period: start and end only.
    const auto tr = sample_line(a, b, ts, {0.0004, std::nullopt, std::nullopt}, 1000.0);
    ASSERT_EQ(tr.size(), 2u);
    EXPECT_EQ(tr.t[0], 0.0);
    EXPECT_EQ(tr.t[1], 0.0004);
  }
  EXPECT_THROW(sample_line(a, b, ts, {1.0, std::nullopt, std::nullopt}, 0.0),
               std::invalid_argument);
  EXPECT_THROW(sample_line(a, b, ts, {1.0, std::nullopt, std::nullopt}, -5.0),
               std::invalid_argument);
}

TEST(SampleLine, PosesVelocitiesAccelerations) {
  const Pose a(0.1, -0.2, 0.3), b(0.4, 0.2, -0.5);
  const Pose d = b - a;
  for (const auto& c : all_profiles()) {
    const TimeScaling ts(c.profile, c.ramp);
    const double T = 0.8;
    const double rate = 10000.0;
    const auto tr = sample_line(a, b, ts, {T, std::nullopt, std::nullopt}, rate);
    ASSERT_EQ(tr.size(), 8001u);
    EXPECT_LT((tr.p.front() - a).norm(), 1e-15);
    EXPECT_LT((tr.p.back() - b).norm(), 1e-15);
    EXPECT_LT(tr.pdot.front().norm(), 1e-15);
    EXPECT_LT(tr.pdot.back().norm(), 1e-15);
    EXPECT_LT((tr.p[4000] - 0.5 * (a + b)).norm(), 1e-14);
    for (std::size_t k = 1; k + 1 < tr.size(); ++k) {
      // On the line through a and b, pointing along d.
      const Pose rel = tr.p[k] - a;
      EXPECT_LT((rel - rel.dot(d) / d.squaredNorm() * d).norm(), 1e-14);
      // Chain rule checked against central differences of the sampled poses.
      const Vec3 fd = (tr.p[k + 1] - tr.p[k - 1]) * (rate / 2);
      EXPECT_LT((tr.pdot[k] - fd).norm(), 1e-6) << c.label << " k " << k;
      const auto bps = breakpoints(c);
      const double tau = tr.t[k] / T;
      const bool near_jerk_jump = std::any_of(bps.begin(), bps.end(), [&](double bp) {
        return std::abs(tau - bp) <= 2.0 / (rate * T);
      });
      if (k % 50 == 0 && !near_jerk_jump) {
        const Vec3 fd2 = (tr.pdot[k + 1] - tr.pdot[k - 1]) * (rate / 2);
        EXPECT_LT((tr.pddot[k] - fd2).norm(), 1e-3) << c.label << " k " << k;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// sample_waypoints

TEST(SampleWaypoints, PassesThroughWaypointsAtRest) {
  const std::vector<Pose> wps{Pose(0, 0, 0), Pose(0.2, 0.1, 0.3), Pose(0.2, 0.1, -0.2),
                              Pose(-0.1, 0.05, -0.2)};
  // Durations chosen off the 100 Hz grid, one per segment (the middle one a pure rotation).
  const std::vector<SegmentTiming> timings{{0.2505, std::nullopt, std::nullopt},
                                           {std::nullopt, 4.0, 5.2},
                                           {0.3, std::nullopt, std::nullopt}};
  const double rate = 100.0;
  for (const auto& c : all_profiles()) {
    const TimeScaling ts(c.profile, c.ramp);
    const auto tr = sample_waypoints(wps, ts, timings, rate);
    std::vector<double> durations{0.2505, segment_duration(wps[1], wps[2], ts, timings[1]), 0.3};
    std::vector<double> begins{0.0};
    for (double d : durations) begins.push_back(begins.back() + d);
    const double total = begins.back();
    EXPECT_EQ(tr.duration(), total);

    for (std::size_t k = 1; k < tr.size(); ++k) ASSERT_GT(tr.t[k] - tr.t[k - 1], 1e-12);
    // Every grid time and every boundary is a sample, and nothing else.
    std::size_t expected = 0;
    for (int k = 0; k / rate <= total; ++k) {
      ++expected;
      EXPECT_TRUE(std::binary_search(tr.t.begin(), tr.t.end(), k / rate)) << k;
    }
    for (std::size_t i = 1; i < begins.size(); ++i) {
      const double g = std::round(begins[i] * rate) / rate;
      if (std::abs(g - begins[i]) > 1e-12) ++expected;
    }
    EXPECT_EQ(tr.size(), expected) << c.label;

    for (std::size_t i = 0; i < wps.size(); ++i) {
      const auto it = std::find(tr.t.begin(), tr.t.end(), begins[i]);
      ASSERT_NE(it, tr.t.end()) << c.label << " waypoint " << i;
      const auto k = static_cast<std::size_t>(it - tr.t.begin());
      EXPECT_LT((tr.p[k] - wps[i]).norm(), 1e-15) << c.label << " waypoint " << i;
      EXPECT_LT(tr.pdot[k].norm(), 1e-12) << c.label << " waypoint " << i;
      EXPECT_LT(tr.pddot[k].norm(), 1e-9) << c.label << " waypoint " << i;
    }

    // Interior samples follow their own segment's scaling.
    for (std::size_t k = 0; k < tr.size(); ++k) {
      const double t = tr.t[k];
      std::size_t s = 0;
      while (s + 1 < durations.size() && t >= begins[s + 1]) ++s;
      const double tau = std::min(1.0, (t - begins[s]) / durations[s]);
      const Pose d = wps[s + 1] - wps[s];
      EXPECT_LT((tr.p[k] - (wps[s] + ts.s(tau) * d)).norm(), 1e-14) << c.label << " t " << t;
      EXPECT_LT((tr.pdot[k] - ts.ds(tau) / durations[s] * d).norm(), 1e-12);
    }
  }
}

TEST(SampleWaypoints, OneTimingForAllAndErrors) {
  const TimeScaling ts(Profile::quintic);
  const std::vector<Pose> wps{Pose(0, 0, 0), Pose(1, 0, 0), Pose(1, 1, 0)};
  const auto tr = sample_waypoints(wps, ts, {{0.5, std::nullopt, std::nullopt}}, 10.0);
  ASSERT_EQ(tr.size(), 11u);  // 0, 0.1, ..., 1.0 with the boundary 0.5 on the grid
  EXPECT_EQ(tr.t[5], 0.5);
  EXPECT_LT((tr.p[5] - wps[1]).norm(), 1e-15);
  EXPECT_LT((tr.p.back() - wps[2]).norm(), 1e-15);

  // 0.7 + 0.1 - 0.7 falls short of 0.1: the last sample must still land on the last waypoint.
  const std::vector<Pose> uneven{Pose(0, 0, 0), Pose(0.3, 0.1, 0.7), Pose(0.123, -0.456, 0.789)};
  const auto tu = sample_waypoints(
      uneven, ts, {{0.7, std::nullopt, std::nullopt}, {0.1, std::nullopt, std::nullopt}}, 1000.0);
  EXPECT_EQ(tu.p.back(), uneven.back());
  EXPECT_EQ(tu.pdot.back(), Vec3::Zero());

  const SegmentTiming one{1.0, std::nullopt, std::nullopt};
  EXPECT_THROW(sample_waypoints({Pose(0, 0, 0)}, ts, {one}, 10.0), std::invalid_argument);
  EXPECT_THROW(sample_waypoints({}, ts, {one}, 10.0), std::invalid_argument);
  EXPECT_THROW(sample_waypoints(wps, ts, {}, 10.0), std::invalid_argument);
  EXPECT_THROW(sample_waypoints(wps, ts, {one, one, one}, 10.0), std::invalid_argument);
  EXPECT_THROW(sample_waypoints(wps, ts, {one}, 0.0), std::invalid_argument);
  // Two equal waypoints cannot be timed by peaks alone.
  EXPECT_THROW(sample_waypoints({Pose(0, 0, 0), Pose(0, 0, 0)}, ts, {{std::nullopt, 4.0, 5.2}},
                                10.0),
               std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// CSV

class CsvTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::random_device rd;
    dir_ = fs::temp_directory_path() /
           ("pkmx_test_trajectory_" + std::string(info->name()) + "_" + std::to_string(rd()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  // Message names the file and the line, and is one line.
  static void expect_error(const fs::path& p, int window, std::size_t line,
                           const std::string& fragment) {
    try {
      load_csv_trajectory(p, window);
      ADD_FAILURE() << "no error for " << p;
    } catch (const TrajectoryFileError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(p.string() + ":" + std::to_string(line) + ": expected "),
                std::string::npos)
          << msg;
      EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
      EXPECT_NE(msg.find(", got "), std::string::npos) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  }
  fs::path dir_;
};

// Irregular but strictly increasing sample times.
std::vector<double> irregular_times(int n, double t0, double h) {
  std::vector<double> t;
  double now = t0;
  for (int i = 0; i < n; ++i) {
    t.push_back(now);
    now += h * (1.0 + 0.6 * std::sin(1.7 * i + 0.3));  // spacing in [0.4 h, 1.6 h]
  }
  return t;
}

std::string csv_of(const std::vector<double>& ts, const std::function<Vec3(double)>& f) {
  std::ostringstream out;
  out << std::setprecision(17) << "t,x,y,phi\n";
  for (double t : ts) {
    const Vec3 p = f(t);
    out << t << ',' << p.x() << ',' << p.y() << ',' << p.z() << '\n';
  }
  return out.str();
}

TEST_F(CsvTest, QuadraticIsExactForAnyWindow) {
  const double t0 = 0.3;
  auto f = [&](double t) {
    const double u = t - t0;
    return Vec3(1 + 2 * u + 3 * u * u, u - 0.5 * u * u, 0.2 - u + 0.7 * u * u);
  };
  auto fd = [&](double t) {
    const double u = t - t0;
    return Vec3(2 + 6 * u, 1 - u, -1 + 1.4 * u);
  };
  const Vec3 fdd(6.0, -1.0, 1.4);
  const auto times = irregular_times(40, t0, 0.01);
  const auto path = write("quad.csv", csv_of(times, f));
  for (int w : {3, 5, 7, 11}) {
    const auto tr = load_csv_trajectory(path, w);
    EXPECT_EQ(tr.name, "quad");
    ASSERT_EQ(tr.size(), times.size());
    for (std::size_t k = 0; k < tr.size(); ++k) {
      EXPECT_EQ(tr.t[k], times[k]);
      EXPECT_EQ(tr.p[k], f(times[k]));  // 17 digits round-trip exactly
      EXPECT_LT((tr.pdot[k] - fd(times[k])).norm(), 1e-9) << "w " << w << " k " << k;
      EXPECT_LT((tr.pddot[k] - fdd).norm(), 1e-7) << "w " << w << " k " << k;
    }
  }
}

// Window 3 interpolates three points; for a cubic d t^3 + ... the interpolation error is
// e(t) = d (t - a)(t - b)(t - c), so the loader must return f' - e' and f'' - e'' exactly.
TEST_F(CsvTest, CubicWindowThreeMatchesInterpolationError) {
  const double d = 2.5;
  auto f = [&](double t) { return Vec3(d * t * t * t - t, 0.5 * t * t, -d * t * t * t); };
  auto f1 = [&](double t) { return Vec3(3 * d * t * t - 1, t, -3 * d * t * t); };
  auto f2 = [&](double t) { return Vec3(6 * d * t, 1.0, -6 * d * t); };
  const auto times = irregular_times(30, 0.1, 0.02);
  const auto tr = load_csv_trajectory(write("cubic.csv", csv_of(times, f)), 3);
  ASSERT_EQ(tr.size(), times.size());
  const std::size_t n = times.size();
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t first = k == 0 ? 0 : (k == n - 1 ? n - 3 : k - 1);
    const double a = times[first], b = times[first + 1], c = times[first + 2], x = times[k];
    const double e1 = (x - b) * (x - c) + (x - a) * (x - c) + (x - a) * (x - b);
    const double e2 = 2 * ((x - a) + (x - b) + (x - c));
    // Cubic coefficient per channel: x: d, y: 0, phi: -d.
    const Vec3 cubic(d, 0.0, -d);
    EXPECT_LT((tr.pdot[k] - (f1(x) - e1 * cubic)).norm(), 1e-9) << k;
    EXPECT_LT((tr.pddot[k] - (f2(x) - e2 * cubic)).norm(), 1e-6) << k;
  }
}

// Times far from zero with small steps: fitting in raw t would be ill-conditioned.
TEST_F(CsvTest, LargeTimeOffsetStaysAccurate) {
  const double t0 = 1e5;
  auto f = [&](double t) {
    const double u = t - t0;
    return Vec3(0.1 + 0.5 * u + 2 * u * u, -0.3 * u, 1.0 + u * u);
  };
  const auto times = irregular_times(25, t0, 1e-3);
  const auto tr = load_csv_trajectory(write("offset.csv", csv_of(times, f)), 7);
  for (std::size_t k = 0; k < tr.size(); ++k) {
    const double u = times[k] - t0;
    EXPECT_LT((tr.pdot[k] - Vec3(0.5 + 4 * u, -0.3, 2 * u)).norm(), 1e-6) << k;
    EXPECT_LT((tr.pddot[k] - Vec3(4.0, 0.0, 2.0)).norm(), 1e-3) << k;
  }
}

TEST_F(CsvTest, CommentsBlankTailCrlfAndSigns) {
  const auto path = write("tidy.csv",
                          "# exported by hand\r\n"
                          "  t,x,y,phi  \r\n"
                          "# a comment between rows\r\n"
                          "0, 0, 0, 0\r\n"
                          "0.1,+0.1,-0.0,1e-1\r\n"
                          "  # indented comment\r\n"
                          "0.2,0.2,0,0.2\r\n"
                          "\r\n"
                          "   \n"
                          "\n");
  const auto tr = load_csv_trajectory(path, 3);
  ASSERT_EQ(tr.size(), 3u);
  EXPECT_EQ(tr.name, "tidy");
  EXPECT_EQ(tr.t[1], 0.1);
  EXPECT_EQ(tr.p[1], Vec3(0.1, 0.0, 0.1));
  EXPECT_LT((tr.pdot[1] - Vec3(1, 0, 1)).norm(), 1e-12);
}

TEST_F(CsvTest, ErrorsNameFileAndLine) {
  const std::string ok_rows = "0,0,0,0\n0.1,1,1,1\n0.2,2,2,2\n";
  expect_error(dir_ / "missing.csv", 5, 0, "readable file");
  expect_error(write("header.csv", "t,x,y\n" + ok_rows), 3, 1, "header");
  expect_error(write("header_case.csv", "# c\nT,x,y,phi\n" + ok_rows), 3, 2, "header");
  expect_error(write("empty.csv", ""), 3, 1, "header");
  expect_error(write("cols.csv", "t,x,y,phi\n0,0,0,0\n0.1,1,1\n"), 3, 3, "4 columns");
  expect_error(write("cols5.csv", "t,x,y,phi\n0,0,0,0,9\n"), 3, 2, "4 columns");
  expect_error(write("nan_text.csv", "t,x,y,phi\n0,0,0,0\n0.1,abc,1,1\n"), 3, 3, "number");
  expect_error(write("trailing.csv", "t,x,y,phi\n0,0,0,0\n0.1,1,1x,1\n"), 3, 3, "'y'");
  expect_error(write("emptyfield.csv", "t,x,y,phi\n0,,0,0\n"), 3, 2, "'x'");
  expect_error(write("nan.csv", "t,x,y,phi\n0,0,0,0\n0.1,1,1,nan\n"), 3, 3, "finite");
  expect_error(write("inf.csv", "t,x,y,phi\n0,0,0,0\n0.1,inf,1,1\n"), 3, 3, "finite");
  expect_error(write("huge.csv", "t,x,y,phi\n0,0,0,0\n0.1,1e999,1,1\n"), 3, 3, "finite");
  expect_error(write("order.csv", "t,x,y,phi\n0,0,0,0\n0.1,1,1,1\n0.1,2,2,2\n"), 3, 4,
               "strictly increasing");
  expect_error(write("back.csv", "t,x,y,phi\n0,0,0,0\n0.1,1,1,1\n0.05,2,2,2\n"), 3, 4,
               "strictly increasing");
  expect_error(write("short.csv", "t,x,y,phi\n" + ok_rows), 5, 4, "at least 5");
  expect_error(write("gap.csv", "t,x,y,phi\n0,0,0,0\n\n0.1,1,1,1\n0.2,2,2,2\n"), 3, 3, "blank");
  const auto good = write("good.csv", "t,x,y,phi\n" + ok_rows);
  expect_error(good, 4, 0, "odd");
  expect_error(good, 1, 0, "odd");
  expect_error(good, 2, 0, "odd");
  EXPECT_NO_THROW(load_csv_trajectory(good, 3));
}

// Bounded input (jobs/README.md, "Limits"): each bound refused naming file and line, before the
// work, and the values just inside each bound accepted.
TEST_F(CsvTest, LimitsAreRefusedNamingFileAndLine) {
  const std::string ok_rows = "0,0,0,0\n0.1,1,1,1\n0.2,2,2,2\n";
  const auto good = write("good.csv", "t,x,y,phi\n" + ok_rows);
  expect_error(good, kMaxCsvWindow + 2, 0, "window from 3 to 1001");
  expect_error(dir_, 3, 0, "a regular file");
  if (fs::exists("/dev/zero")) expect_error("/dev/zero", 3, 0, "a regular file");
  // Samples closer than 1e-6 s would make the fitted accelerations overflow.
  expect_error(write("close.csv", "t,x,y,phi\n0,0,0,0\n1e-300,1,1,1\n2e-300,2,2,2\n"), 3, 3, "+ 1e-6");
  const auto close_ok = load_csv_trajectory(write("close_ok.csv", "t,x,y,phi\n0,0,0,0\n1e-6,1e-6,0,0\n2e-6,2e-6,0,0\n"), 3);
  EXPECT_NEAR(close_ok.pdot[1].x(), 1.0, 1e-6);
  expect_error(write("long.csv", "t,x,y,phi\n0,0,0,0\n1,1,1,1\n1000002,2,2,2\n"), 3, 4, "at most 1e6 s");
  expect_error(write("big.csv", "t,x,y,phi\n0,0,0,0\n0.1,2e9,1,1\n0.2,2,2,2\n"), 3, 3, "magnitude at most 1e9");
  expect_error(write("denormal.csv", "t,x,y,phi\n0,0,0,0\n0.1,1,1e-310,1\n0.2,2,2,2\n"), 3, 3, "not denormal");
  // Size: a sparse file beyond 128 MiB is refused from its size alone, without being read.
  {
    const fs::path huge = write("huge_file.csv", "t,x,y,phi\n");
    fs::resize_file(huge, kMaxCsvBytes + 1);
    expect_error(huge, 3, 0, "at most 128 MiB");
  }
  // Rows: one more than 1e6 is refused at that row.
  {
    std::string text = "t,x,y,phi\n";
    text.reserve(kMaxCsvSamples * 12);
    for (std::size_t k = 0; k <= kMaxCsvSamples; ++k) text += std::to_string(k) + "e-5,0,0,0\n";
    expect_error(write("rows.csv", text), 3, kMaxCsvSamples + 2, "at most 1000000 data rows");
  }
}

}  // namespace
}  // namespace pkmx
