#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/evaluate.hpp"
#include "core/kinematics.hpp"
#include "test_designs.hpp"

namespace pkmx {
namespace {

double wrap(double a) { return std::remainder(a, 2.0 * M_PI); }

// Random poses that are reachable, in the given mode, at least `margin` from both singularities.
std::vector<Pose> good_poses(const Design& d, WorkingMode mode, int count, double margin, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> xy(-0.6, 0.6), phi(-0.6, 0.6);
  std::vector<Pose> out;
  for (int tries = 0; tries < 200000 && static_cast<int>(out.size()) < count; ++tries) {
    const Pose p(xy(rng), xy(rng), phi(rng));
    const IkResult ik = inverse_kinematics(d, p, mode);
    if (!ik.reachable) continue;
    const Jacobians j = jacobians(d, p, ik);
    if (j.type1_margin > margin && j.type2_margin > margin) out.push_back(p);
  }
  return out;
}

TEST(InverseKinematics, SatisfiesLoopClosureAndModeDefinitionInEveryMode) {
  const Design d = test::paper_like_design();
  for (const WorkingMode mode : all_working_modes()) {
    const auto poses = good_poses(d, mode, 20, 1e-3, 11u + mode.bits);
    ASSERT_GE(poses.size(), 10u) << mode.to_string();
    for (const Pose& p : poses) {
      const IkResult ik = inverse_kinematics(d, p, mode);
      for (int i = 0; i < 3; ++i) {
        const Leg& leg = d.legs[static_cast<std::size_t>(i)];
        const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
        EXPECT_NEAR((s.elbow_M - leg.base()).norm(), leg.crank_length, 1e-12);
        EXPECT_NEAR((s.platform_B - s.elbow_M).norm(), leg.coupler_length, 1e-12);
        EXPECT_LT((s.platform_B - platform_joint_world(leg, p)).norm(), 1e-15);
        const double z = cross2(s.elbow_M - s.base_A, s.platform_B - s.elbow_M);
        EXPECT_EQ(z > 0 ? 1 : -1, mode.sign(i)) << mode.to_string() << " leg " << i;
        EXPECT_NEAR(s.alpha(),
                    std::atan2((s.platform_B - s.elbow_M).y(), (s.platform_B - s.elbow_M).x()), 1e-12);
      }
    }
  }
}

TEST(ForwardKinematics, RoundTripsInverseKinematicsInAllEightModes) {
  const Design d = test::paper_like_design();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> nudge(-2e-3, 2e-3);
  int checked = 0;
  for (const WorkingMode mode : all_working_modes()) {
    for (const Pose& p : good_poses(d, mode, 25, 1e-2, 100u + mode.bits)) {
      const IkResult ik = inverse_kinematics(d, p, mode);
      const Pose guess = p + Pose(nudge(rng), nudge(rng), nudge(rng));
      const auto fk = forward_kinematics(d, ik.theta(), guess);
      ASSERT_TRUE(fk.has_value()) << mode.to_string();
      EXPECT_LT((fk->head<2>() - p.head<2>()).norm(), 1e-10);
      EXPECT_LT(std::abs(wrap(fk->z() - p.z())), 1e-10);
      // The assembly is kept: IK of the FK pose in the same mode gives the same crank angles.
      const IkResult back = inverse_kinematics(d, *fk, mode);
      for (int i = 0; i < 3; ++i) EXPECT_LT(std::abs(wrap(back.theta()(i) - ik.theta()(i))), 1e-9);
      ++checked;
    }
  }
  EXPECT_GE(checked, 150);
}

TEST(Jacobians, MatchCentralFiniteDifferencesOfInverseKinematics) {
  const Design d = test::paper_like_design();
  const double h = 1e-6;
  for (const WorkingMode mode : all_working_modes()) {
    for (const Pose& p : good_poses(d, mode, 8, 5e-2, 300u + mode.bits)) {
      const IkResult ik = inverse_kinematics(d, p, mode);
      const Mat3 J = jacobians(d, p, ik).J();
      Mat3 fd;
      for (int k = 0; k < 3; ++k) {
        const Vec3 tp = inverse_kinematics(d, p + h * Vec3::Unit(k), mode).theta();
        const Vec3 tm = inverse_kinematics(d, p - h * Vec3::Unit(k), mode).theta();
        for (int i = 0; i < 3; ++i) fd(i, k) = wrap(tp(i) - tm(i)) / (2 * h);
      }
      // Central differences err by O(h^2 |theta'''|) plus rounding O(eps/h) ~ 1e-10: 1e-6
      // relative to the largest entry is loose for both.
      EXPECT_LT((fd - J).norm(), 1e-6 * J.norm()) << mode.to_string() << "\nJ=\n" << J << "\nfd=\n" << fd;
    }
  }
}

TEST(Jacobians, RowsOfJpAndJthetaFollowEquation35) {
  const Design d = test::paper_like_design();
  const Pose p = test::central_pose();
  const IkResult ik = inverse_kinematics(d, p, WorkingMode{5});
  const Jacobians jac = jacobians(d, p, ik, true);
  for (int i = 0; i < 3; ++i) {
    const Leg& leg = d.legs[static_cast<std::size_t>(i)];
    const LegSolution& s = ik.legs[static_cast<std::size_t>(i)];
    // J_theta_ii = l1 l2 sin(alpha - theta)
    EXPECT_NEAR(jac.J_theta(i), leg.crank_length * leg.coupler_length * std::sin(s.alpha() - s.theta()), 1e-12);
  }
  EXPECT_NEAR(jac.det_Jp, jac.J_p.determinant(), 1e-15);
  EXPECT_GT(jac.type2_margin, 0.0);
  EXPECT_LE(jac.type2_margin, 1.0);
  EXPECT_GT(jac.type2_inverse_condition, 0.0);
  EXPECT_LE(jac.type2_inverse_condition, 1.0);
}

TEST(JointRates, MatchFiniteDifferencesAlongAMotion) {
  const Design d = test::paper_like_design();
  // p(t) = p0 + a sin(w t): analytic pdot, pddot.
  const Pose p0 = test::central_pose();
  const Vec3 a(0.05, -0.04, 0.1), w(3.0, 2.0, 5.0);
  auto pose = [&](double t) { return Pose(p0 + a.cwiseProduct((w * t).array().sin().matrix())); };
  auto vel = [&](double t) { return Vec3(a.cwiseProduct(w).cwiseProduct((w * t).array().cos().matrix())); };
  auto acc = [&](double t) {
    return Vec3(-a.cwiseProduct(w).cwiseProduct(w).cwiseProduct((w * t).array().sin().matrix()));
  };
  const WorkingMode mode{3};
  const double h = 1e-5;
  for (double t = 0.0; t < 1.0; t += 0.13) {
    const IkResult ik = inverse_kinematics(d, pose(t), mode);
    ASSERT_TRUE(ik.reachable);
    const JointRates r = joint_rates(d, pose(t), vel(t), acc(t), ik);
    const IkResult ip = inverse_kinematics(d, pose(t + h), mode), im = inverse_kinematics(d, pose(t - h), mode);
    Vec3 td_fd, ad_fd, tdd_fd;
    for (int i = 0; i < 3; ++i) {
      td_fd(i) = wrap(ip.theta()(i) - im.theta()(i)) / (2 * h);
      ad_fd(i) = wrap(ip.alpha()(i) - im.alpha()(i)) / (2 * h);
      tdd_fd(i) = (wrap(ip.theta()(i) - ik.theta()(i)) - wrap(ik.theta()(i) - im.theta()(i))) / (h * h);
    }
    EXPECT_LT((r.theta_dot - td_fd).norm(), 1e-6 * (1 + r.theta_dot.norm()));
    EXPECT_LT((r.alpha_dot - ad_fd).norm(), 1e-6 * (1 + r.alpha_dot.norm()));
    // Second differences: truncation O(h^2) plus rounding O(eps / h^2) ~ 2e-6.
    EXPECT_LT((r.theta_ddot - tdd_fd).norm(), 1e-4 * (1 + r.theta_ddot.norm()));
    // alpha_ddot from velocity differences of alpha_dot.
    const JointRates rp = joint_rates(d, pose(t + h), vel(t + h), acc(t + h), ip);
    const JointRates rm = joint_rates(d, pose(t - h), vel(t - h), acc(t - h), im);
    EXPECT_LT((r.alpha_ddot - (rp.alpha_dot - rm.alpha_dot) / (2 * h)).norm(), 1e-6 * (1 + r.alpha_ddot.norm()));
    EXPECT_LT((r.theta_ddot - (rp.theta_dot - rm.theta_dot) / (2 * h)).norm(), 1e-6 * (1 + r.theta_ddot.norm()));
  }
}

TEST(InverseKinematics, UnreachablePoseIsFlaggedWithLegAndAmount) {
  const Design d = test::paper_like_design();
  const Pose far(3.0, 0.0, 0.0);
  const PoseEvaluation ev = evaluate_pose(d, far, Vec3(0.1, 0, 0), Vec3(1, 0, 0), WorkingMode{7});
  EXPECT_EQ(ev.status, PoseStatus::unreachable);
  EXPECT_FALSE(ev.ik.reachable);
  ASSERT_GE(ev.ik.failed_leg, 0);
  EXPECT_GT(ev.ik.violation, 0.0);
  const Leg& leg = d.legs[static_cast<std::size_t>(ev.ik.failed_leg)];
  const double dist = (platform_joint_world(leg, far) - leg.base()).norm();
  EXPECT_NEAR(ev.ik.violation, dist - leg.crank_length - leg.coupler_length, 1e-12);
  EXPECT_NE(ev.reason().find("leg " + std::to_string(ev.ik.failed_leg + 1)), std::string::npos) << ev.reason();
  EXPECT_TRUE(ev.tau.allFinite());
  for (const LegSolution& s : ev.ik.legs) {
    EXPECT_TRUE(std::isfinite(s.theta()) && std::isfinite(s.alpha()));
  }
}

TEST(InverseKinematics, TooCloseToBaseIsUnreachableWhenLinksDiffer) {
  Design d = test::paper_like_design();
  d.legs[0].crank_length = 1.0;
  d.legs[0].coupler_length = 0.5;
  // Put B_1 right next to A_1: closer than l1 - l2 = 0.5.
  const Vec2 target = d.legs[0].base() + Vec2(0.1, 0.0);
  const LegSolution s = solve_leg(d.legs[0], d.legs[0].base(), target, +1);
  EXPECT_FALSE(s.reachable);
  EXPECT_FALSE(s.too_far);
  EXPECT_NEAR(s.violation, 0.4, 1e-12);
}

TEST(Singularities, StretchedLegIsTypeIAndGivesNoNaN) {
  const Design d = test::paper_like_design();
  const Leg& leg = d.legs[0];
  // Choose C so that B_1 lies exactly l1 + l2 from A_1 straight below it.
  const double phi = 0.1;
  const Vec2 B = leg.base() + (leg.crank_length + leg.coupler_length) * Vec2(0.0, -1.0);
  const Vec2 C = B - rotate(phi, leg.platform_joint);
  const Pose p(C.x(), C.y(), phi);
  const PoseEvaluation ev = evaluate_pose(d, p, Vec3(0.2, 0.1, 0.3), Vec3(1, 1, 1), WorkingMode{7});
  ASSERT_NE(ev.status, PoseStatus::unreachable) << ev.reason();
  EXPECT_LT(ev.jac.type1_margin, 1e-7);
  if (ev.ok()) {
    EXPECT_TRUE(ev.tau.allFinite());
  } else {
    EXPECT_EQ(ev.status, PoseStatus::type1_singular);
    EXPECT_FALSE(ev.reason().empty());
  }
}

TEST(Singularities, TypeIIRootOfDetJpIsFlaggedAndMarginsAgree) {
  const Design d = test::paper_like_design();
  const WorkingMode mode{7};
  // Scan phi at fixed (x, y) for a sign change of det J_p, then bisect onto the root.
  const double x = 0.05, y = -0.03;
  auto det_at = [&](double phi) {
    const Pose p(x, y, phi);
    const IkResult ik = inverse_kinematics(d, p, mode);
    return ik.reachable ? jacobians(d, p, ik).det_Jp : std::nan("");
  };
  double lo = 0, hi = 0;
  bool found = false;
  for (double phi = -1.5; phi < 1.5 && !found; phi += 0.01) {
    const double a = det_at(phi), b = det_at(phi + 0.01);
    if (std::isfinite(a) && std::isfinite(b) && a * b < 0) {
      lo = phi;
      hi = phi + 0.01;
      found = true;
    }
  }
  ASSERT_TRUE(found) << "no Type II crossing on the scan";
  const double sign_lo = det_at(lo) > 0 ? 1.0 : -1.0;
  for (int k = 0; k < 200 && hi - lo > 1e-16; ++k) {
    const double mid = 0.5 * (lo + hi);
    (det_at(mid) > 0 ? 1.0 : -1.0) == sign_lo ? lo = mid : hi = mid;
  }
  const Pose p(x, y, 0.5 * (lo + hi));
  const PoseEvaluation ev = evaluate_pose(d, p, Vec3(0.1, 0.1, 0.1), Vec3(1, 1, 1), mode, true);
  EXPECT_LT(ev.jac.type2_margin, 1e-12);
  EXPECT_LT(ev.jac.type2_inverse_condition, 1e-12);
  EXPECT_EQ(ev.status, PoseStatus::type2_singular);
  EXPECT_TRUE(ev.tau.allFinite());
  // A little away from the root the margin grows and the torques are finite, large.
  const PoseEvaluation near = evaluate_pose(d, Pose(x, y, p.z() + 1e-4), Vec3(0.1, 0.1, 0.1), Vec3(1, 1, 1), mode);
  EXPECT_TRUE(near.ok());
  EXPECT_GT(near.jac.type2_margin, 1e-7);
  EXPECT_TRUE(near.tau.allFinite());
}

TEST(Singularities, MarginsStayInUnitInterval) {
  const Design d = test::paper_like_design();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  int n = 0;
  for (int k = 0; k < 5000; ++k) {
    const Pose p(u(rng), u(rng), u(rng));
    const IkResult ik = inverse_kinematics(d, p, WorkingMode{static_cast<std::uint8_t>(k % 8)});
    if (!ik.reachable) continue;
    const Jacobians j = jacobians(d, p, ik, true);
    ASSERT_GE(j.type1_margin, 0.0);
    ASSERT_LE(j.type1_margin, 1.0);
    ASSERT_GE(j.type2_margin, 0.0);
    ASSERT_LE(j.type2_margin, 1.0);
    // |N_i| <= sigma_max gives |det N| / prod |N_i| >= sigma_2 sigma_3 / sigma_max^2 >=
    // (sigma_min / sigma_max)^2: the Hadamard margin can only vanish where the SVD one does.
    EXPECT_GE(j.type2_margin + 1e-14, j.type2_inverse_condition * j.type2_inverse_condition);
    ++n;
  }
  EXPECT_GT(n, 500);
}

}  // namespace
}  // namespace pkmx
