// The per-pose SIMD kernel (core/pose_kernel.hpp) against the scalar reference route, on every
// Highway target compiled in and supported by this CPU, each forced in turn: every field of the
// evaluation, bit for bit.
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "core/evaluate.hpp"
#include "core/pose_kernel.hpp"
#include "core/simd_targets.hpp"
#include "test_designs.hpp"
#include "../support/dispatch_targets.hpp"
#include "../support/route_bits.hpp"

namespace pkmx {
namespace {

// Bit for bit in the portable build; to route_bits.hpp's tolerance under PKMX_NATIVE.
using test::same_route_value;

void expect_identical(const PoseEvaluation& a, const PoseEvaluation& b, const std::string& where) {
  ASSERT_EQ(a.status, b.status) << where;
  // How far the rates and torques amplify a rounding difference (route_bits.hpp; PKMX_NATIVE only).
  const double c = 1.0 / std::max(1e-300, std::min(b.jac.type1_margin, b.jac.type2_margin));
  EXPECT_EQ(a.ik.reachable, b.ik.reachable) << where;
  EXPECT_EQ(a.ik.failed_leg, b.ik.failed_leg) << where;
  EXPECT_TRUE(same_route_value(a.ik.violation, b.ik.violation)) << where;
  EXPECT_EQ(a.ik.mode, b.ik.mode) << where;
  for (std::size_t i = 0; i < 3; ++i) {
    const LegSolution &s = a.ik.legs[i], &t = b.ik.legs[i];
    const std::string leg = where + " leg " + std::to_string(i);
    EXPECT_EQ(s.reachable, t.reachable) << leg;
    EXPECT_EQ(s.too_far, t.too_far) << leg;
    EXPECT_TRUE(same_route_value(s.violation, t.violation)) << leg;
    EXPECT_TRUE(same_route_value(s.base_A, t.base_A)) << leg;
    EXPECT_TRUE(same_route_value(s.elbow_M, t.elbow_M)) << leg;
    EXPECT_TRUE(same_route_value(s.platform_B, t.platform_B)) << leg;
    EXPECT_TRUE(same_route_value(s.u_theta, t.u_theta)) << leg;
    EXPECT_TRUE(same_route_value(s.u_alpha, t.u_alpha)) << leg;
    EXPECT_TRUE(same_route_value(s.sin_gap, t.sin_gap)) << leg;
  }
  EXPECT_TRUE(same_route_value(a.jac.J_p, b.jac.J_p)) << where;
  EXPECT_TRUE(same_route_value(a.jac.J_theta, b.jac.J_theta)) << where;
  EXPECT_TRUE(same_route_value(a.jac.det_Jp, b.jac.det_Jp)) << where;
  EXPECT_TRUE(same_route_value(a.jac.type1_margin, b.jac.type1_margin)) << where;
  EXPECT_TRUE(same_route_value(a.jac.type2_margin, b.jac.type2_margin)) << where;
  EXPECT_TRUE(same_route_value(a.jac.type2_inverse_condition, b.jac.type2_inverse_condition)) << where;
  EXPECT_TRUE(same_route_value(a.rates.theta_dot, b.rates.theta_dot, c)) << where;
  EXPECT_TRUE(same_route_value(a.rates.alpha_dot, b.rates.alpha_dot, c)) << where;
  EXPECT_TRUE(same_route_value(a.rates.theta_ddot, b.rates.theta_ddot, c)) << where;
  EXPECT_TRUE(same_route_value(a.rates.alpha_ddot, b.rates.alpha_ddot, c)) << where;
  EXPECT_TRUE(same_route_value(a.tau, b.tau, c)) << where;
  EXPECT_TRUE(same_route_value(a.force, b.force, c)) << where;
}

/// A random machine around the paper's, with gravity in the plane and carriages on some.
Design random_design(std::mt19937_64& rng, int k) {
  std::uniform_real_distribution<double> u(-1, 1);
  Design d = test::paper_like_design();
  for (Leg& leg : d.legs) {
    leg.base0 += 0.1 * Vec2(u(rng), u(rng));
    const double a = 3 * u(rng);
    leg.rail = Vec2(std::cos(a), std::sin(a));
    leg.offset = 0.3 * u(rng);
    leg.crank_length = 1.0 + 0.3 * u(rng);
    leg.coupler_length = k % 17 == 0 ? leg.crank_length : 1.0 + 0.3 * u(rng);
    leg.platform_joint = 0.25 * Vec2(u(rng), u(rng));
    leg.crank = {0.4 + 0.1 * u(rng), 0.5 + 0.3 * u(rng), 0.03 + 0.01 * u(rng)};
    leg.coupler = {0.35 + 0.1 * u(rng), 0.5 + 0.3 * u(rng), 0.03 + 0.01 * u(rng)};
    leg.carriage_mass = k % 3 == 0 ? 0.0 : 1 + u(rng);
  }
  d.gravity = k % 2 ? Vec2(0, -9.81) : Vec2(0.3 * u(rng), 0.3 * u(rng));
  d.characteristic_length = platform_circumradius(d);
  return d;
}

// The pkmx executable links src/cli/hwy_runtime.cpp instead of libhwy.so: its CPU detection must
// give libhwy's own answer (this binary links libhwy.so), target for target among those compiled.
TEST(SimdTargets, DetectionAgreesWithHighwaysLibrary) {
  hwy::SetSupportedTargetsForTest(0);  // libhwy's detection, no test override
  const std::int64_t ours = simd::detect_targets() & HWY_TARGETS;
  const std::int64_t theirs = hwy::SupportedTargets() & HWY_TARGETS;
  for (std::int64_t bits = HWY_TARGETS; bits != 0; bits &= bits - 1) {
    const std::int64_t target = bits & -bits;
    EXPECT_EQ((ours & target) != 0, (theirs & target) != 0) << hwy::TargetName(target);
  }
  EXPECT_NE(simd::detect_targets() & HWY_SCALAR, 0);  // the fallback is always there (compiled or not)
}

// in_reach (the batch route's test for lanes out of reach) is inverse_kinematics' verdict, on
// poses in and out of reach and on legs exactly stretched or folded (both reachable).
TEST(InReach, AgreesWithInverseKinematics) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  int in = 0, out = 0;
  for (int k = 0; k < 20000; ++k) {
    Design d = random_design(rng, k);
    const double reach = k % 3 == 0 ? 2.5 : 0.8;
    const Pose p(reach * u(rng), reach * u(rng), 2 * u(rng));
    if (k % 13 == 0) {  // one leg exactly stretched (or, with equal lengths, folded onto its base)
      Leg& leg = d.legs[static_cast<std::size_t>(k % 3)];
      leg.coupler_length = std::max(0.1, (platform_joint_world(leg, p) - leg.base()).norm() - leg.crank_length);
    }
    const WorkingMode mode{static_cast<std::uint8_t>(k % 8)};
    const bool ik = inverse_kinematics(d, p, mode).reachable;
    ASSERT_EQ(in_reach(d, p, std::cos(p.z()), std::sin(p.z())), ik) << "case " << k;
    (ik ? in : out) += 1;
  }
  EXPECT_GE(in, 2000);
  EXPECT_GE(out, 2000);
  const Pose nan_pose(std::nan(""), 0.0, 0.0);
  EXPECT_FALSE(in_reach(test::paper_like_design(), nan_pose, 1.0, 0.0));
}

TEST(PoseKernel, EveryDispatchTargetGivesTheScalarRouteBits) {
  std::set<std::string> targets;
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    hwy::SetSupportedTargetsForTest(target);
    const std::string name = pose_kernel::dispatch_target_name();
    EXPECT_EQ(name, hwy::TargetName(target));
    targets.insert(name);
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    std::map<PoseStatus, int> statuses, batch_statuses;
    for (int k = 0; k < 3000; ++k) {
      Design d = random_design(rng, k);
      const double reach = k % 5 == 0 ? 2.0 : 0.6;  // some poses out of reach
      Pose p(reach * u(rng), reach * u(rng), 2 * u(rng));
      if (k % 23 == 0) p = Pose(0, 0, 0);
      if (k % 29 == 0) {  // one leg exactly stretched: Type I
        Leg& leg = d.legs[static_cast<std::size_t>(k % 3)];
        leg.coupler_length = std::max(0.1, (platform_joint_world(leg, p) - leg.base()).norm() - leg.crank_length);
      }
      Vec3 v(u(rng), u(rng), 3 * u(rng)), a(5 * u(rng), 5 * u(rng), 10 * u(rng));
      if (k % 11 == 0) v.setZero(), a.setZero();
      const WorkingMode mode{static_cast<std::uint8_t>(k % 8)};
      const bool svd = k % 4 == 3;
      const PoseEvaluation scalar = evaluate_pose_scalar(d, p, v, a, mode, svd);
      const std::string where = name + " case " + std::to_string(k);
      expect_identical(evaluate_pose(d, p, v, a, mode, svd), scalar, where);
      const PoseEvaluator evaluator(d);
      expect_identical(evaluator.evaluate(p, v, a, mode, svd), scalar, where + " (evaluator)");
      ++statuses[scalar.status];
      // A batch of poses near p through the lanes-across-poses kernel, 1 to kMaxBatch of them.
      const std::size_t count = 1 + static_cast<std::size_t>(k) % PoseEvaluator::kMaxBatch;
      std::vector<Pose> ps(count);
      std::vector<Vec3> vs(count), as(count);
      for (std::size_t j = 0; j < count; ++j) {
        ps[j] = p + 0.05 * Vec3(u(rng), u(rng), u(rng));
        vs[j] = v + Vec3(u(rng), u(rng), u(rng));
        as[j] = a + Vec3(u(rng), u(rng), u(rng));
      }
      if (k % 29 == 0) ps[count / 2] = p;  // the Type I pose inside a batch
      std::vector<PoseBrief> briefs(count);
      evaluator.evaluate_briefs(ps.data(), vs.data(), as.data(), count, mode, briefs.data());
      for (std::size_t j = 0; j < count; ++j) {
        const PoseEvaluation e = evaluate_pose_scalar(d, ps[j], vs[j], as[j], mode);
        const std::string at = where + " batch pose " + std::to_string(j);
        ASSERT_EQ(briefs[j].status, e.status) << at;
        EXPECT_TRUE(same_route_value(briefs[j].type1_margin, e.jac.type1_margin)) << at;
        EXPECT_TRUE(same_route_value(briefs[j].type2_margin, e.jac.type2_margin)) << at;
        EXPECT_TRUE(same_route_value(briefs[j].det_Jp, e.jac.det_Jp)) << at;
        EXPECT_TRUE(same_route_value(briefs[j].tau, e.tau, 1.0 / std::max(1e-300, std::min(e.jac.type1_margin, e.jac.type2_margin))))
            << at;
        ++batch_statuses[e.status];
      }
    }
    EXPECT_GE(batch_statuses[PoseStatus::ok], 10000) << name;
    EXPECT_GE(batch_statuses[PoseStatus::unreachable], 1000) << name;
    EXPECT_GE(batch_statuses[PoseStatus::type1_singular], 10) << name;
    EXPECT_GE(statuses[PoseStatus::ok], 1000) << name;
    EXPECT_GE(statuses[PoseStatus::unreachable], 100) << name;
    EXPECT_GE(statuses[PoseStatus::type1_singular], 10) << name;
  }
  test::end_of_forced_targets(targets);
}

// The moving-axis batch kernel (evaluate_moving_poses) against evaluate_pose_scalar with the
// axes' positions as the legs' offsets and their rates as AxisMotion, on every target: status,
// margins, det J_p, tau, the axis forces, the crank rates and u(theta), for 1 to kBlock poses
// with random axis states (some poses out of reach, some exactly stretched legs).
TEST(PoseKernel, MovingAxesEveryDispatchTargetGivesTheScalarRouteBits) {
  std::set<std::string> targets;
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    hwy::SetSupportedTargetsForTest(target);
    const std::string name = pose_kernel::dispatch_target_name();
    targets.insert(name);
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> u(-1, 1);
    std::map<PoseStatus, int> statuses;
    for (int k = 0; k < 1500; ++k) {
      const Design d = random_design(rng, k);
      const double reach = k % 5 == 0 ? 2.0 : 0.6;
      const Pose p(reach * u(rng), reach * u(rng), 2 * u(rng));
      const std::size_t count = 1 + static_cast<std::size_t>(k) % pose_kernel::kBlock;
      pose_kernel::PoseBlock block;
      pose_kernel::AxisBlock axes;
      std::vector<Design> designs(count, d);
      std::vector<Pose> ps(count);
      std::vector<Vec3> vs(count), as(count);
      std::vector<AxisMotion> motion(count);
      block.count = count;
      for (std::size_t j = 0; j < pose_kernel::kBlock; ++j) {
        const std::size_t jj = std::min(j, count - 1);
        if (j < count) {
          ps[j] = p + 0.05 * Vec3(u(rng), u(rng), u(rng));
          vs[j] = Vec3(u(rng), u(rng), 3 * u(rng));
          as[j] = Vec3(5 * u(rng), 5 * u(rng), 10 * u(rng));
          for (int i = 0; i < 3; ++i) {
            designs[j].legs[static_cast<std::size_t>(i)].offset = 0.3 * u(rng);
            motion[j].s_dot(i) = k % 7 == 0 ? 0.0 : 2 * u(rng);
            motion[j].s_ddot(i) = k % 7 == 0 ? 0.0 : 20 * u(rng);
          }
          if (k % 29 == 0 && j == count / 2) {  // one leg exactly stretched: Type I
            Leg& leg = designs[j].legs[static_cast<std::size_t>(k % 3)];
            leg.offset = 0.0;
            const double dist = (platform_joint_world(leg, ps[j]) - leg.base()).norm();
            if (dist > 0.2 + leg.crank_length) {
              for (Design& e : designs) e.legs[static_cast<std::size_t>(k % 3)].coupler_length = dist - leg.crank_length;
            }
          }
        }
        block.x[j] = ps[jj].x();
        block.y[j] = ps[jj].y();
        block.cos_phi[j] = std::cos(ps[jj].z());
        block.sin_phi[j] = std::sin(ps[jj].z());
        block.xd[j] = vs[jj].x(), block.yd[j] = vs[jj].y(), block.phid[j] = vs[jj].z();
        block.xdd[j] = as[jj].x(), block.ydd[j] = as[jj].y(), block.phidd[j] = as[jj].z();
        for (std::size_t i = 0; i < 3; ++i) {
          axes.s[i][j] = designs[jj].legs[i].offset;
          axes.s_dot[i][j] = motion[jj].s_dot(static_cast<int>(i));
          axes.s_ddot[i][j] = motion[jj].s_ddot(static_cast<int>(i));
        }
      }
      // Packed after any coupler change (the offsets are the block's, not the design's).
      const pose_kernel::LegLanes packed = pose_kernel::pack_legs(designs[0]);
      pose_kernel::PoseSummary out;
      pose_kernel::MovingSummary moving;
      pose_kernel::evaluate_moving_poses(packed, pose_kernel::kModeSigns[k % 8], block, axes, out, moving);
      const WorkingMode mode{static_cast<std::uint8_t>(k % 8)};
      for (std::size_t j = 0; j < count; ++j) {
        const PoseEvaluation e = evaluate_pose_scalar(designs[j], ps[j], vs[j], as[j], mode, false, &motion[j]);
        const std::string at = name + " case " + std::to_string(k) + " pose " + std::to_string(j);
        ++statuses[e.status];
        if (out.regular[j] == 0.0) {
          // Not regular: the caller takes the scalar route; only out-of-reach or degenerate legs.
          EXPECT_FALSE(e.ok() && e.jac.type1_margin > 1e-6) << at;
          continue;
        }
        ASSERT_NE(e.status, PoseStatus::unreachable) << at;
        EXPECT_TRUE(same_route_value(out.type1_margin[j], e.jac.type1_margin)) << at;
        EXPECT_TRUE(same_route_value(out.type2_margin[j], e.jac.type2_margin)) << at;
        EXPECT_TRUE(same_route_value(out.det_Jp[j], e.jac.det_Jp)) << at;
        if (!e.ok()) continue;
        const double c = 1.0 / std::max(1e-300, std::min(e.jac.type1_margin, e.jac.type2_margin));
        EXPECT_TRUE(same_route_value(Vec3(out.tau0[j], out.tau1[j], out.tau2[j]), e.tau, c)) << at;
        for (std::size_t i = 0; i < 3; ++i) {
          const int r = static_cast<int>(i);
          EXPECT_TRUE(same_route_value(moving.force[i][j], e.force(r), c)) << at << " leg " << i;
          EXPECT_TRUE(same_route_value(moving.theta_dot[i][j], e.rates.theta_dot(r), c)) << at << " leg " << i;
          EXPECT_TRUE(same_route_value(moving.u_theta_x[i][j], e.ik.legs[i].u_theta.x())) << at << " leg " << i;
          EXPECT_TRUE(same_route_value(moving.u_theta_y[i][j], e.ik.legs[i].u_theta.y())) << at << " leg " << i;
        }
      }
    }
    EXPECT_GE(statuses[PoseStatus::ok], 5000) << name;
    EXPECT_GE(statuses[PoseStatus::unreachable], 500) << name;
    EXPECT_GE(statuses[PoseStatus::type1_singular], 5) << name;
  }
  test::end_of_forced_targets(targets);
}

}  // namespace
}  // namespace pkmx
