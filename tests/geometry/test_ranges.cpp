// Orientation ranges (maximal, dexterous and the paper's total workspace) and trajectory
// containment against the inverse kinematics.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "core/kinematics.hpp"
#include "core/trajectory.hpp"
#include "geometry/workspace.hpp"
#include "geometry_fixtures.hpp"

namespace pkmx::geometry {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(OrientationRange, BoundsBracketAndTighten) {
  const Design d = test::cobem_design();
  double gap_max_prev = 1e300, gap_dex_prev = 1e300;
  for (const int n : {3, 9, 33}) {
    const OrientationRangeWorkspace max_ws = maximal_workspace(d, 0.0, 0.735, n);
    const OrientationRangeWorkspace dex_ws = dexterous_workspace(d, 0.0, 0.735, n);
    ASSERT_EQ(max_ws.phi.size(), static_cast<std::size_t>(n));
    EXPECT_DOUBLE_EQ(max_ws.phi.front(), 0.0);
    EXPECT_DOUBLE_EQ(max_ws.phi.back(), 0.735);
    EXPECT_NEAR(max_ws.delta, 2.0 * 0.2 * std::sin(0.735 / (n - 1) / 4.0), 1e-15);
    EXPECT_DOUBLE_EQ(max_ws.area_lower, max_ws.region.area());
    EXPECT_DOUBLE_EQ(dex_ws.area_upper, dex_ws.region.area());
    EXPECT_LE(max_ws.area_lower, max_ws.area_upper);
    EXPECT_LE(dex_ws.area_lower, dex_ws.area_upper);
    EXPECT_LE(dex_ws.area_upper, max_ws.area_lower);
    // Every sampled constant-orientation workspace lies between the two.
    for (const double phi : max_ws.phi) {
      const double a = constant_orientation_workspace(d, phi).area();
      EXPECT_LE(a, max_ws.area_lower + 1e-12);
      EXPECT_GE(a, dex_ws.area_upper - 1e-12);
    }
    const double gap_max = max_ws.area_upper - max_ws.area_lower;
    const double gap_dex = dex_ws.area_upper - dex_ws.area_lower;
    EXPECT_LT(gap_max, gap_max_prev);
    EXPECT_LT(gap_dex, gap_dex_prev);
    gap_max_prev = gap_max;
    gap_dex_prev = gap_dex;
  }
  // With 33 samples the sets are known to about 1 %.
  const OrientationRangeWorkspace fine = maximal_workspace(d, 0.0, 0.735, 33);
  EXPECT_LT(fine.area_upper - fine.area_lower, 0.02 * fine.area_lower);
}

TEST(OrientationRange, BoundsContainAFineScanEstimate) {
  // The true maximal and dexterous sets, estimated by Monte Carlo with a 361-orientation ring scan
  // per point, must lie between the exact bounds of a coarse 5-sample computation.
  std::mt19937_64 rng(5);
  const Design d = test::random_design(rng);
  const double phi_min = -0.3, phi_max = 0.5;
  const OrientationRangeWorkspace max_ws = maximal_workspace(d, phi_min, phi_max, 5);
  const OrientationRangeWorkspace dex_ws = dexterous_workspace(d, phi_min, phi_max, 5);
  ASSERT_GT(max_ws.area_lower, 0.0);
  std::vector<std::array<Ring, 3>> rings;
  for (int k = 0; k <= 360; ++k) rings.push_back(leg_rings(d, phi_min + (phi_max - phi_min) * k / 360.0));
  // Sample in the box of the outer bound.
  Box box;
  for (const double phi : max_ws.phi) {
    const std::array<Ring, 3> r = leg_rings(d, phi);
    const std::array<Ring, 3> wide = {Ring{r[0].centre, std::max(0.0, r[0].r_inner - max_ws.delta), r[0].r_outer + max_ws.delta},
                                      Ring{r[1].centre, std::max(0.0, r[1].r_inner - max_ws.delta), r[1].r_outer + max_ws.delta},
                                      Ring{r[2].centre, std::max(0.0, r[2].r_inner - max_ws.delta), r[2].r_outer + max_ws.delta}};
    const Box b = Workspace::intersection_of(wide).bounding_box();
    box.x_min = std::min(box.x_min, b.x_min);
    box.y_min = std::min(box.y_min, b.y_min);
    box.x_max = std::max(box.x_max, b.x_max);
    box.y_max = std::max(box.y_max, b.y_max);
  }
  std::uniform_real_distribution<double> ux(box.x_min, box.x_max), uy(box.y_min, box.y_max);
  const double box_area = (box.x_max - box.x_min) * (box.y_max - box.y_min);
  const int n = 10000;
  int in_any = 0, in_all = 0;
  for (int k = 0; k < n; ++k) {
    const Vec2 p(ux(rng), uy(rng));
    bool any = false, all = true;
    for (const auto& r : rings) {
      const bool in = inside_rings(r, p);
      any = any || in;
      all = all && in;
    }
    in_any += any ? 1 : 0;
    in_all += all ? 1 : 0;
  }
  const auto check = [&](int hits, double lower, double upper) {
    const double f = static_cast<double>(hits) / n;
    const double est = box_area * f, se = box_area * std::sqrt(f * (1.0 - f) / n);
    EXPECT_GE(est, lower - 4.0 * se);
    EXPECT_LE(est, upper + 4.0 * se);
  };
  check(in_any, max_ws.area_lower, max_ws.area_upper);
  check(in_all, dex_ws.area_lower, dex_ws.area_upper);
}

TEST(OrientationRange, SingleOrientationIsTheConstantOrientationWorkspace) {
  const Design d = test::cobem_design();
  const double a = constant_orientation_workspace(d, 0.3).area();
  const OrientationRangeWorkspace m = maximal_workspace(d, 0.3, 0.3, 1);
  const OrientationRangeWorkspace x = dexterous_workspace(d, 0.3, 0.3, 4);
  EXPECT_DOUBLE_EQ(m.delta, 0.0);
  EXPECT_NEAR(m.area_lower, a, 1e-12 * a);
  EXPECT_NEAR(m.area_upper, a, 1e-12 * a);
  EXPECT_NEAR(x.area_lower, a, 1e-12 * a);
  EXPECT_NEAR(x.area_upper, a, 1e-12 * a);
  EXPECT_THROW(maximal_workspace(d, 0.5, 0.3, 3), std::invalid_argument);
  EXPECT_THROW(dexterous_workspace(d, 0.0, 0.3, 0), std::invalid_argument);
}

TEST(TotalWorkspace, ContainsTheMaximalWorkspaceAndReducesForAPointPlatform) {
  const Design d = test::cobem_design();
  const Workspace total = total_workspace(d);
  const OrientationRangeWorkspace full = maximal_workspace(d, -kPi, kPi, 24, false);
  EXPECT_LE(full.area_lower, total.area() + 1e-12);
  EXPECT_TRUE(std::isnan(full.area_upper));
  // Every sampled piece lies inside the total workspace: its points are inside.
  for (const double phi : {0.0, 1.0, 2.5}) {
    for (const auto& line : constant_orientation_workspace(d, phi).polylines(0.05)) {
      for (const Vec2& p : line) EXPECT_TRUE(inside_rings(total_workspace_rings(d), p, 1e-9));
    }
  }
  // Rings of Eqs. (40)-(41) for a 1 m + 1 m leg and b = 0.2: [0, 2.2] about A_i.
  const std::array<Ring, 3> rings = total_workspace_rings(d);
  EXPECT_DOUBLE_EQ(rings[0].r_inner, 0.0);
  EXPECT_DOUBLE_EQ(rings[0].r_outer, 2.2);
  // b between r_min and r_max gives 0; b < r_min gives r_min - b; b > r_max gives b - r_max.
  Design e = d;
  e.legs[1].crank_length = 1.0;
  e.legs[1].coupler_length = 0.5;  // r_min = 0.5 > b = 0.2
  e.legs[2].crank_length = 0.05;
  e.legs[2].coupler_length = 0.05;  // r_max = 0.1 < b = 0.2
  const std::array<Ring, 3> er = total_workspace_rings(e);
  EXPECT_NEAR(er[1].r_inner, 0.3, 1e-15);
  EXPECT_NEAR(er[1].r_outer, 1.7, 1e-15);
  EXPECT_NEAR(er[2].r_inner, 0.1, 1e-15);
  EXPECT_NEAR(er[2].r_outer, 0.3, 1e-15);
  // With the platform joints at C, orientation does not matter: total = constant orientation.
  Design point = d;
  for (Leg& leg : point.legs) leg.platform_joint = Vec2::Zero();
  const double a = constant_orientation_workspace(point, 0.4).area();
  EXPECT_NEAR(total_workspace(point).area(), a, 1e-12 * a);
}

std::vector<Pose> line_samples(const Pose& a, const Pose& b, int n) {
  std::vector<Pose> out;
  for (int k = 0; k < n; ++k) out.push_back(a + (b - a) * (static_cast<double>(k) / (n - 1)));
  return out;
}

TEST(TrajectoryContainment, AgreesWithInverseKinematics) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int inside = 0, outside = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const Design d = test::random_design(rng);
    const Pose a(0.6 * u(rng), 0.6 * u(rng), u(rng));
    const Pose b(0.6 * u(rng), 0.6 * u(rng), u(rng));
    const std::vector<Pose> samples = line_samples(a, b, 200);
    const Containment c = trajectory_containment(d, samples);
    std::int64_t first = -1;
    for (std::size_t k = 0; k < samples.size() && first < 0; ++k) {
      if (!inverse_kinematics(d, samples[k], WorkingMode{static_cast<std::uint8_t>(trial % 8)}).reachable) {
        first = static_cast<std::int64_t>(k);
      }
    }
    EXPECT_EQ(c.inside, first < 0) << "trial " << trial;
    EXPECT_EQ(c.first_outside, first) << "trial " << trial;
    if (!c.inside) {
      const IkResult ik = inverse_kinematics(d, samples[static_cast<std::size_t>(first)], WorkingMode{});
      EXPECT_FALSE(ik.legs[static_cast<std::size_t>(c.leg)].reachable);
      EXPECT_LT(c.min_clearance, 0.0);
    } else {
      EXPECT_GE(c.min_clearance, -1e-15);
    }
    (c.inside ? inside : outside) += 1;
    // The exact workspace at each sample's own orientation agrees (every 20th sample).
    for (std::size_t k = 0; k < samples.size(); k += 20) {
      const Pose& p = samples[k];
      const bool ik = inverse_kinematics(d, p, WorkingMode{}).reachable;
      EXPECT_EQ(constant_orientation_workspace(d, p.z()).contains({p.x(), p.y()}), ik);
    }
  }
  EXPECT_GT(inside, 5);
  EXPECT_GT(outside, 5);
}

TEST(TrajectoryContainment, PaperTrajectoryIsInsideAndBoundaryTouchIsReachable) {
  const Design d = test::cobem_design();
  const TimeScaling quintic(Profile::quintic);
  SegmentTiming timing;
  timing.peak_linear_acceleration = 4.0;
  timing.peak_angular_acceleration = 5.2;
  const SampledTrajectory t = sample_line({-0.2, -0.2, 0.0}, {0.2, 0.2, 0.735}, quintic, timing, 1000.0);
  const Containment c = trajectory_containment(d, t.p);
  EXPECT_TRUE(c.inside);
  EXPECT_GT(c.min_clearance, 0.1);
  // A leg exactly stretched (|A B| = l1 + l2 in doubles) is reachable for the IK and inside.
  Design s;
  for (Leg& leg : s.legs) leg.base0 = Vec2::Zero();
  s.legs[0].base0 = Vec2(-2.0, 0.0);
  const std::vector<Pose> touch = {Pose(0.0, 0.0, 0.0)};
  EXPECT_TRUE(inverse_kinematics(s, touch[0], WorkingMode{}).reachable);
  EXPECT_TRUE(trajectory_containment(s, touch).inside);
  EXPECT_NEAR(trajectory_containment(s, touch).min_clearance, 0.0, 1e-15);
  // |A B| = 0.8 but l1 + l2 = 0.7 + 0.1 rounds to 0.7999999999999999: one ulp "too far" in
  // doubles, reachable for the IK by its tolerance, and so inside.
  Design r = s;
  r.legs[0].base0 = Vec2(-0.8, 0.0);
  r.legs[0].crank_length = 0.7;
  r.legs[0].coupler_length = 0.1;
  ASSERT_GT(0.8, 0.7 + 0.1);
  EXPECT_TRUE(inverse_kinematics(r, touch[0], WorkingMode{}).reachable);
  EXPECT_TRUE(trajectory_containment(r, touch).inside);
  // No samples: inside, infinite clearance.
  EXPECT_TRUE(trajectory_containment(d, {}).inside);
}

}  // namespace
}  // namespace pkmx::geometry
