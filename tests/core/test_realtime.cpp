// The real-time API (core/realtime.hpp): no allocation, evaluate_pose's bits, statuses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <type_traits>

#include "core/evaluate.hpp"
#include "core/realtime.hpp"
#include "support/alloc_counter.hpp"
#include "test_designs.hpp"

namespace pkmx {
namespace {

// The calls themselves are noexcept (the arguments are declval: Eigen's constructors are not).
static_assert(noexcept(rt::inverse_dynamics(std::declval<const rt::PreparedDesign&>(), std::declval<const Pose&>(),
                                            std::declval<const Vec3&>(), std::declval<const Vec3&>())));
static_assert(noexcept(rt::inverse_dynamics(std::declval<const rt::PreparedDesign&>(), std::declval<const Pose&>(),
                                            std::declval<const Vec3&>(), std::declval<const Vec3&>(),
                                            std::declval<const rt::AxisState&>())));
static_assert(noexcept(rt::prepare(std::declval<const Design&>(), std::declval<WorkingMode>(),
                                   std::declval<rt::PreparedDesign&>())));

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same_bits(const Vec3& a, const Vec3& b) {
  return same_bits(a.x(), b.x()) && same_bits(a.y(), b.y()) && same_bits(a.z(), b.z());
}

/// The Result must hold exactly the evaluation's numbers (zeros where they are undefined).
void expect_same(const rt::Result& r, const PoseEvaluation& ev, int k) {
  ASSERT_EQ(static_cast<int>(r.status), static_cast<int>(ev.status)) << "pose " << k;
  if (ev.status == PoseStatus::unreachable) {
    EXPECT_TRUE(same_bits(r.theta, Vec3::Zero())) << k;
    EXPECT_TRUE(same_bits(r.tau, Vec3::Zero())) << k;
    return;
  }
  EXPECT_TRUE(same_bits(r.theta, ev.ik.theta())) << k;
  EXPECT_TRUE(same_bits(r.margins.type1, ev.jac.type1_margin)) << k;
  EXPECT_TRUE(same_bits(r.margins.type2, ev.jac.type2_margin)) << k;
  EXPECT_TRUE(same_bits(r.margins.det_Jp, ev.jac.det_Jp)) << k;
  if (ev.ok()) {
    EXPECT_TRUE(same_bits(r.tau, ev.tau)) << k;
    EXPECT_TRUE(same_bits(r.force, ev.force)) << k;
  } else {
    EXPECT_TRUE(same_bits(r.tau, Vec3::Zero())) << k;
  }
}

struct RandomMotion {
  std::mt19937_64 rng{20261218};
  std::uniform_real_distribution<double> pos{-1.2, 1.2}, ang{-0.6, 0.6}, rate{-2.0, 2.0}, axis{-0.3, 0.3};
  Pose pose() { return {pos(rng), pos(rng), ang(rng)}; }
  Vec3 rates() { return {rate(rng), rate(rng), rate(rng)}; }
  Vec3 axes() { return {axis(rng), axis(rng), axis(rng)}; }
};

TEST(Realtime, GivesEvaluatePoseBitsOnRandomPosesAndModes) {
  Design d = test::paper_like_design();
  d.gravity = Vec2(0.3, -9.81);
  for (Leg& leg : d.legs) leg.carriage_mass = 0.7;
  RandomMotion m;
  int ok = 0, unreachable = 0;
  for (const WorkingMode mode : all_working_modes()) {
    rt::PreparedDesign prepared;
    ASSERT_EQ(rt::prepare(d, mode, prepared), rt::Status::ok);
    for (int k = 0; k < 2000; ++k) {
      const Pose p = m.pose();
      const Vec3 v = m.rates(), a = m.rates();
      const PoseEvaluation ev = evaluate_pose(d, p, v, a, mode);
      expect_same(rt::inverse_dynamics(prepared, p, v, a), ev, k);
      ok += ev.ok();
      unreachable += ev.status == PoseStatus::unreachable;
      // Moving axes: evaluate_pose of the design with the offsets moved, and the axes' rates.
      rt::AxisState axes{m.axes(), m.rates(), m.rates()};
      Design moved = d;
      for (int i = 0; i < 3; ++i) moved.legs[static_cast<std::size_t>(i)].offset = axes.s(i);
      const AxisMotion motion{axes.s_dot, axes.s_ddot};
      expect_same(rt::inverse_dynamics(prepared, p, v, a, axes), evaluate_pose(moved, p, v, a, mode, false, &motion), k);
    }
  }
  // Every kind of outcome on the way (most poses ok, some out of reach).
  RecordProperty("ok", ok);
  RecordProperty("unreachable", unreachable);
  EXPECT_GT(ok, 1000);
  EXPECT_GT(unreachable, 100);
}

TEST(Realtime, AllocatesNothing) {
  const Design d = test::paper_like_design();
  rt::PreparedDesign prepared[8];
  for (const WorkingMode mode : all_working_modes()) {
    ASSERT_EQ(rt::prepare(d, mode, prepared[mode.bits]), rt::Status::ok);
  }
  RandomMotion m;
  volatile double sink = 0;
  const long before = test::g_allocations.load();
  for (int k = 0; k < 4000; ++k) {
    const rt::PreparedDesign& pd = prepared[k % 8];
    const rt::Result r = rt::inverse_dynamics(pd, m.pose(), m.rates(), m.rates());
    const rt::Result r2 = rt::inverse_dynamics(pd, m.pose(), m.rates(), m.rates(), {m.axes(), m.rates(), m.rates()});
    sink = sink + r.tau.sum() + r2.force.sum() + static_cast<double>(r.status);
  }
  EXPECT_EQ(test::g_allocations.load() - before, 0);
}

TEST(Realtime, ReportsUnreachableByStatus) {
  rt::PreparedDesign prepared;
  ASSERT_EQ(rt::prepare(test::paper_like_design(), WorkingMode{5}, prepared), rt::Status::ok);
  const rt::Result r = rt::inverse_dynamics(prepared, Pose(5.0, 0.0, 0.0), Vec3::Zero(), Vec3::Zero());
  EXPECT_EQ(r.status, rt::Status::unreachable);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(same_bits(r.tau, Vec3::Zero()));
  EXPECT_STREQ(rt::to_string(r.status), "unreachable");
}

TEST(Realtime, ReportsTypeOneSingularityByStatus) {
  // Leg 1 stretched straight: B_1 exactly l1 + l2 from A_1.
  Design d = test::paper_like_design();
  for (Leg& leg : d.legs) leg.offset = 0.0;
  Leg& leg = d.legs[0];
  leg.crank_length = 1.0;
  leg.coupler_length = 1.0;
  leg.platform_joint = Vec2(0.0, 0.0);
  const Pose p(leg.base0.x(), leg.base0.y() - 2.0, 0.0);
  rt::PreparedDesign prepared;
  ASSERT_EQ(rt::prepare(d, WorkingMode{7}, prepared), rt::Status::ok);
  const rt::Result r = rt::inverse_dynamics(prepared, p, Vec3(0.1, 0, 0), Vec3::Zero());
  EXPECT_EQ(r.status, rt::Status::type1_singular);
  EXPECT_TRUE(same_bits(r.tau, Vec3::Zero()));
  expect_same(r, evaluate_pose(d, p, Vec3(0.1, 0, 0), Vec3::Zero(), WorkingMode{7}), 0);
}

TEST(Realtime, ReportsTypeTwoSingularityByStatus) {
  // Every coupler ends at the platform centre: J_p's phi column is zero, det J_p = 0 everywhere.
  Design d = test::paper_like_design();
  for (Leg& leg : d.legs) leg.platform_joint = Vec2::Zero();
  rt::PreparedDesign prepared;
  ASSERT_EQ(rt::prepare(d, WorkingMode{7}, prepared), rt::Status::ok);
  const rt::Result r = rt::inverse_dynamics(prepared, test::central_pose(), Vec3::Zero(), Vec3::Zero());
  EXPECT_EQ(r.status, rt::Status::type2_singular);
  EXPECT_EQ(r.margins.type2, 0.0);
  EXPECT_TRUE(same_bits(r.tau, Vec3::Zero()));
}

TEST(Realtime, RefusesBadInputDesignsAndUnpreparedUse) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  rt::PreparedDesign unprepared;
  EXPECT_FALSE(unprepared.prepared());
  EXPECT_EQ(rt::inverse_dynamics(unprepared, test::central_pose(), Vec3::Zero(), Vec3::Zero()).status,
            rt::Status::not_prepared);

  rt::PreparedDesign prepared;
  ASSERT_EQ(rt::prepare(test::paper_like_design(), WorkingMode{3}, prepared), rt::Status::ok);
  EXPECT_TRUE(prepared.prepared());
  EXPECT_EQ(prepared.mode(), WorkingMode{3});
  EXPECT_EQ(rt::inverse_dynamics(prepared, Pose(nan, 0, 0), Vec3::Zero(), Vec3::Zero()).status,
            rt::Status::invalid_input);
  EXPECT_EQ(rt::inverse_dynamics(prepared, test::central_pose(), Vec3(0, inf, 0), Vec3::Zero()).status,
            rt::Status::invalid_input);
  EXPECT_EQ(rt::inverse_dynamics(prepared, test::central_pose(), Vec3::Zero(), Vec3::Zero(),
                                 {Vec3(0, 0, nan), Vec3::Zero(), Vec3::Zero()}).status,
            rt::Status::invalid_input);

  Design bad = test::paper_like_design();
  bad.legs[1].crank_length = 0.0;
  EXPECT_EQ(rt::prepare(bad, WorkingMode{3}, prepared), rt::Status::invalid_design);
  EXPECT_FALSE(prepared.prepared());  // a failed prepare leaves nothing usable behind
  bad = test::paper_like_design();
  bad.legs[2].rail = Vec2(1.0, 1.0);
  EXPECT_EQ(rt::prepare(bad, WorkingMode{3}, prepared), rt::Status::invalid_design);
  bad = test::paper_like_design();
  bad.platform.mass = nan;
  EXPECT_EQ(rt::prepare(bad, WorkingMode{3}, prepared), rt::Status::invalid_design);
  EXPECT_EQ(rt::prepare(test::paper_like_design(), WorkingMode{8}, prepared), rt::Status::invalid_design);
}

}  // namespace
}  // namespace pkmx
