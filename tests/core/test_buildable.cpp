#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "core/buildable.hpp"
#include "core/kinematics.hpp"
#include "engine/buildable.hpp"
#include "test_designs.hpp"

namespace pkmx {
namespace {

// Closest distance between two segments by dense sampling of both (an upper bound, tight to
// the sampling step).
double sampled_distance(const Vec2& a0, const Vec2& a1, const Vec2& b0, const Vec2& b1, int n = 400) {
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= n; ++i) {
    const Vec2 p = a0 + (a1 - a0) * (static_cast<double>(i) / n);
    best = std::min(best, point_segment_distance(p, b0, b1));
  }
  for (int j = 0; j <= n; ++j) {
    const Vec2 q = b0 + (b1 - b0) * (static_cast<double>(j) / n);
    best = std::min(best, point_segment_distance(q, a0, a1));
  }
  return best;
}

TEST(Capsules, ClosedFormCases) {
  // Parallel, 0.3 apart, overlapping in x.
  EXPECT_NEAR(segment_distance({0, 0}, {1, 0}, {0.5, 0.3}, {1.5, 0.3}), 0.3, 1e-15);
  // Crossing.
  EXPECT_EQ(segment_distance({0, 0}, {1, 1}, {0, 1}, {1, 0}), 0.0);
  // Touching: an end point on the other segment.
  EXPECT_EQ(segment_distance({0, 0}, {1, 0}, {0.5, 0.0}, {0.5, 1.0}), 0.0);
  // End to end, collinear, 0.25 apart.
  EXPECT_NEAR(segment_distance({0, 0}, {1, 0}, {1.25, 0}, {2, 0}), 0.25, 1e-15);
  // End to end at an angle: the closest pair is the two ends.
  EXPECT_NEAR(segment_distance({0, 0}, {1, 0}, {1.3, 0.4}, {2, 1}), 0.5, 1e-15);
  // Triangle: inside, outside.
  const std::array<Vec2, 3> t{Vec2(0, 0), Vec2(1, 0), Vec2(0, 1)};
  EXPECT_EQ(segment_triangle_distance({0.1, 0.1}, {0.2, 0.2}, t), 0.0);
  EXPECT_NEAR(segment_triangle_distance({2, 0}, {2, 1}, t), 1.0, 1e-15);
}

TEST(Capsules, MatchBruteForceOnRandomSegments) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 300; ++k) {
    const Vec2 a0(u(rng), u(rng)), a1(u(rng), u(rng)), b0(u(rng), u(rng)), b1(u(rng), u(rng));
    const double d = segment_distance(a0, a1, b0, b1);
    const double s = sampled_distance(a0, a1, b0, b1);
    EXPECT_LE(d, s + 1e-12);
    EXPECT_NEAR(d, s, 1e-2) << k;
    if (d > 0.0) EXPECT_FALSE(segments_intersect(a0, a1, b0, b1));
  }
}

// A 3RRR whose leg 1 crank is folded through leg 2's crank at the given pose.
IkResult crossed_ik() {
  IkResult ik;
  ik.reachable = true;
  const Vec2 A[3] = {{0, 0}, {2, 0}, {1, 2}};
  const Vec2 M[3] = {{1.5, 0.5}, {1.0, 0.8}, {1.0, 1.2}};  // crank 1 and crank 2 cross
  const Vec2 B[3] = {{1.1, 1.0}, {1.2, 0.9}, {1.0, 1.1}};
  for (int i = 0; i < 3; ++i) {
    ik.legs[i].base_A = A[i];
    ik.legs[i].elbow_M = M[i];
    ik.legs[i].platform_B = B[i];
  }
  return ik;
}

TEST(Clearance, ALegFoldedThroughAnotherIsNegative) {
  Design d = test::paper_like_design();
  for (auto& b : d.build) b.crank = {0.02, 0};
  const PoseClearance c = pose_clearance(d, crossed_ik());
  EXPECT_NEAR(c.links.value, -0.04, 1e-12);  // crossing cores: minus both half-widths
  EXPECT_EQ(c.links.body_a, kCrankBody + 0);
  EXPECT_EQ(c.links.body_b, kCrankBody + 1);
  // On different layers they cannot collide.
  d.build[1].crank.layer = 1;
  EXPECT_GT(pose_clearance(d, crossed_ik()).links.value, -0.04);
}

TEST(Clearance, NegativeAtTheSampleWhereLegsMeet) {
  const Design base = test::paper_like_design();
  // A motion along x; widen the couplers until some sample interferes, then check that the
  // stored sample is the one whose pose gives the smallest clearance.
  SampledTrajectory traj;
  for (int k = 0; k <= 40; ++k) {
    traj.t.push_back(0.01 * k);
    traj.p.push_back(Pose(-0.2 + 0.01 * k, -0.03, 0.1));
    traj.pdot.push_back(Vec3(1.0, 0.0, 0.0));
    traj.pddot.push_back(Vec3::Zero());
  }
  const WorkingMode mode{7};
  const BuildMetrics thin = evaluate_build(base, traj, mode, {});
  ASSERT_TRUE(thin.evaluated);
  Design wide = base;
  for (auto& b : wide.build) b.coupler.width = b.crank.width = 0.5 * thin.min_clearance + 0.01;
  const BuildMetrics m = evaluate_build(wide, traj, mode, {});
  ASSERT_TRUE(m.evaluated);
  EXPECT_LT(m.min_clearance, 0.0);
  const std::size_t k = static_cast<std::size_t>(m.min_clearance_sample);
  const PoseClearance at = pose_clearance(wide, inverse_kinematics(wide, traj.p[k], mode));
  EXPECT_EQ(at.all.value, m.min_clearance);
  for (const Pose& p : traj.p) EXPECT_GE(pose_clearance(wide, inverse_kinematics(wide, p, mode)).all.value, m.min_clearance);
}

TEST(JointAngles, MatchThetaAndAlpha) {
  const Design d = test::paper_like_design();
  const Pose p = test::central_pose();
  for (const WorkingMode mode : all_working_modes()) {
    const IkResult ik = inverse_kinematics(d, p, mode);
    ASSERT_TRUE(ik.reachable);
    const JointAngles a = joint_angles(ik, p);
    const Vec3 theta = ik.theta(), alpha = ik.alpha();
    for (int i = 0; i < 3; ++i) {
      const Vec2 arm = -rotate(p.z(), d.legs[i].platform_joint);  // from B_i towards C
      EXPECT_NEAR(std::sin(a.elbow[i]), std::sin(alpha[i] - theta[i]), 1e-12);
      EXPECT_NEAR(std::cos(a.elbow[i]), std::cos(alpha[i] - theta[i]), 1e-12);
      EXPECT_NEAR(std::sin(a.platform_joint[i]), std::sin(alpha[i] - std::atan2(arm.y(), arm.x())), 1e-12);
      EXPECT_NEAR(std::cos(a.platform_joint[i]), std::cos(alpha[i] - std::atan2(arm.y(), arm.x())), 1e-12);
      EXPECT_EQ(a.elbow[i] > 0.0, mode.sign(i) > 0);  // the mode is the elbow's side
    }
  }
}

TEST(Accuracy, ResolutionMapMatchesFiniteDifferencesAndTheWorstVertex) {
  Design d = test::paper_like_design();
  for (int i = 0; i < 3; ++i) {
    d.build[i].crank_resolution = 1e-3 * (1 + i);
    d.build[i].carriage_resolution = 2e-4 * (3 - i);
  }
  const Pose p = test::central_pose();
  const WorkingMode mode{5};
  const IkResult ik = inverse_kinematics(d, p, mode);
  const Jacobians jac = jacobians(d, p, ik);
  const Eigen::Matrix<double, 3, 6> K = resolution_map(d, ik, jac);
  // Column j: perturb theta_j (forward kinematics) or s_j (IK at the same pose moves theta,
  // so move s and solve FK with the unperturbed theta).
  const double h = 1e-6;
  const Vec3 theta = ik.theta();
  for (int j = 0; j < 3; ++j) {
    Vec3 t = theta;
    t[j] += h;
    const auto q = forward_kinematics(d, t, p);
    ASSERT_TRUE(q);
    const Vec3 fd = (*q - p) / h;
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(K(r, j), fd[r], 1e-5) << r << j;
    Design moved = d;
    moved.legs[j].offset += h;
    const auto qs = forward_kinematics(moved, theta, p);
    ASSERT_TRUE(qs);
    const Vec3 fds = (*qs - p) / h;
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(K(r, 3 + j), fds[r], 1e-5) << r << j;
  }
  for (const std::array<bool, 3> moving : {std::array<bool, 3>{}, std::array<bool, 3>{true, false, true}}) {
    const PoseError e = resolution_error(d, ik, jac, moving);
    const PoseError v = resolution_error_vertices(d, ik, jac, moving);
    EXPECT_NEAR(e.position, v.position, 1e-15);
    EXPECT_NEAR(e.orientation, v.orientation, 1e-15);
    // No point inside the box does worse.
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int k = 0; k < 200; ++k) {
      Eigen::Matrix<double, 6, 1> dq;
      for (int j = 0; j < 3; ++j) {
        dq[j] = u(rng) * d.build[j].crank_resolution;
        dq[3 + j] = moving[j] ? u(rng) * d.build[j].carriage_resolution : 0.0;
      }
      const Vec3 dp = K * dq;
      EXPECT_LE(std::hypot(dp.x(), dp.y()), e.position + 1e-15);
      EXPECT_LE(std::abs(dp.z()), e.orientation + 1e-15);
    }
  }
  const double dex = dexterity(d, jac);
  EXPECT_GT(dex, 0.0);
  EXPECT_LE(dex, 1.0);
}

TEST(Footprint, MatchesABruteForceSweep) {
  Design d = test::paper_like_design();
  for (int i = 0; i < 3; ++i) d.build[i] = {{0.02 + 0.01 * i, 0}, {0.015, 0}, 0.0, 0.0};
  d.platform_shape.width = 0.03;
  SampledTrajectory traj;
  for (int k = 0; k <= 20; ++k) {
    traj.t.push_back(0.01 * k);
    traj.p.push_back(Pose(-0.1 + 0.01 * k, 0.05 - 0.005 * k, 0.02 * k));
    traj.pdot.push_back(Vec3::Zero());
    traj.pddot.push_back(Vec3::Zero());
  }
  const std::array<bool, 3> moving{true, false, true};
  const WorkingMode mode{7};
  const BuildMetrics m = evaluate_build(d, traj, mode, moving);
  ASSERT_TRUE(m.evaluated);
  // Brute force: points along every body and around each at its half-width, every sample.
  Box box;
  auto disc = [&](const Vec2& c, double r) {
    for (int a = 0; a < 360; ++a) {
      const double t = a * std::numbers::pi / 180.0;
      box.add(Vec2(c + r * Vec2(std::cos(t), std::sin(t))));
    }
  };
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = d.legs[i];
    if (moving[i]) {
      for (int s = 0; s <= 100; ++s) box.add(Vec2(leg.base0 + (-0.5 + 0.01 * s) * leg.stroke * leg.rail));
    } else {
      box.add(leg.base());
    }
  }
  for (const Pose& p : traj.p) {
    const IkResult ik = inverse_kinematics(d, p, mode);
    for (int i = 0; i < 3; ++i) {
      const LegSolution& s = ik.legs[i];
      for (int q = 0; q <= 50; ++q) {
        disc(s.base_A + (s.elbow_M - s.base_A) * (q / 50.0), d.build[i].crank.width);
        disc(s.elbow_M + (s.platform_B - s.elbow_M) * (q / 50.0), d.build[i].coupler.width);
      }
      const LegSolution& n = ik.legs[(i + 1) % 3];
      for (int q = 0; q <= 50; ++q) disc(s.platform_B + (n.platform_B - s.platform_B) * (q / 50.0), d.platform_shape.width);
    }
  }
  EXPECT_NEAR(m.footprint_width, box.width(), 1e-4);
  EXPECT_NEAR(m.footprint_height, box.height(), 1e-4);
  EXPECT_NEAR(m.footprint_area, m.footprint_width * m.footprint_height, 1e-15);
}

TEST(BuildLimits, EachLimitHasItsOwnStatus) {
  BuildMetrics m;
  m.evaluated = true;
  m.min_clearance = 0.01;
  m.min_clearance_sample = 4;
  m.elbow_min = {0.5, 0.5, 0.5};
  m.elbow_max = {2.0, 2.0, 2.0};
  m.platform_joint_min = {-1.0, -1.0, -1.0};
  m.platform_joint_max = {1.0, 1.0, 1.0};
  m.max_motor_speed = 2.0;
  m.max_motor_acceleration = 20.0;
  m.max_position_error = 1e-3;
  m.max_orientation_error = 1e-2;
  m.min_dexterity = 0.2;
  m.footprint_width = 2.0;
  m.footprint_height = 1.5;
  std::int32_t fail = 0;
  const StudyLimits open;
  EXPECT_EQ(build_status(m, open, fail), DesignStatus::feasible);
  auto with = [&](auto set) {
    StudyLimits l;
    set(l);
    return build_status(m, l, fail);
  };
  EXPECT_EQ(with([](StudyLimits& l) { l.min_clearance = 0.02; }), DesignStatus::interference);
  EXPECT_EQ(fail, 4);
  EXPECT_EQ(with([](StudyLimits& l) { l.elbow_range = Range{0.6, 3.0}; }), DesignStatus::elbow_range);
  EXPECT_EQ(with([](StudyLimits& l) { l.platform_joint_range = Range{-0.5, 1.5}; }), DesignStatus::platform_joint_range);
  EXPECT_EQ(with([](StudyLimits& l) { l.max_motor_speed = 1.0; }), DesignStatus::motor_speed);
  EXPECT_EQ(with([](StudyLimits& l) { l.max_motor_acceleration = 10.0; }), DesignStatus::motor_acceleration);
  EXPECT_EQ(with([](StudyLimits& l) { l.max_position_error = 1e-4; }), DesignStatus::position_error);
  EXPECT_EQ(with([](StudyLimits& l) { l.max_orientation_error = 1e-3; }), DesignStatus::orientation_error);
  EXPECT_EQ(with([](StudyLimits& l) { l.min_dexterity = 0.5; }), DesignStatus::dexterity);
  EXPECT_EQ(with([](StudyLimits& l) { l.max_footprint = std::array<double, 2>{3.0, 1.0}; }), DesignStatus::footprint);
  EXPECT_EQ(with([](StudyLimits& l) { l.max_footprint = std::array<double, 2>{3.0, 2.0}; }), DesignStatus::feasible);
  for (int s = kDesignStatusCount; s < kAllDesignStatusCount; ++s) {
    EXPECT_STRNE(to_string(static_cast<DesignStatus>(s)), "unknown");
  }
}

}  // namespace
}  // namespace pkmx
