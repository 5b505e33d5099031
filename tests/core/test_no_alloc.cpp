// Proves the per-pose evaluation and the online evaluation's sample loop allocate nothing: the
// global operator new is counted.
#include <gtest/gtest.h>

#include "core/evaluate.hpp"
#include "engine/online.hpp"
#include "support/alloc_counter.hpp"
#include "test_designs.hpp"

namespace pkmx {
namespace {

TEST(NoAllocation, EvaluatePoseAllocatesNothing) {
  const Design d = test::paper_like_design();
  const Vec3 v(0.1, -0.2, 0.3), a(1.0, 2.0, -3.0);
  volatile double sink = 0;
  const long before = test::g_allocations.load();
  for (int k = 0; k < 1000; ++k) {
    const PoseEvaluation ev = evaluate_pose(d, test::central_pose() + Vec3(1e-4 * k, 0, 0), v, a,
                                            WorkingMode{static_cast<std::uint8_t>(k % 8)});
    sink = sink + ev.tau.sum();
  }
  EXPECT_EQ(test::g_allocations.load() - before, 0);
  // The counter itself works: a vector allocates.
  const long mark = test::g_allocations.load();
  std::vector<double> v3(3);
  EXPECT_GT(test::g_allocations.load(), mark);
  sink = sink + v3[0];
}

// Both online routes along a trajectory with moving axes (the table and the paths built before).
TEST(NoAllocation, OnlineEvaluationAllocatesNothing) {
  Design d = test::paper_like_design();
  d.gravity = Vec2(0.0, -9.81);
  for (Leg& leg : d.legs) leg.carriage_mass = 0.4;
  const SampledTrajectory traj = sample_line(Pose(-0.12, -0.08, 0.0), Pose(0.12, 0.1, 0.3),
                                             TimeScaling(Profile::quintic), SegmentTiming{0.5, std::nullopt, std::nullopt},
                                             400.0);
  const AxisPathBasis basis(5, traj.duration());
  const AxisPathTable table(basis, traj.t);
  const TrajectoryLanes trig(traj);
  const std::vector<double> v0 = {-0.05, 0.0, -0.08, 0.0, -0.05}, v2 = {0.05, 0.0, 0.08, 0.02, 0.05};
  const AxisPaths paths{&table, {std::span<const double>(v0), {}, std::span<const double>(v2)}};
  const StudyLimits limits;
  volatile double sink = 0;
  const long before = test::g_allocations.load();
  for (int k = 0; k < 8; ++k) {
    const WorkingMode mode{static_cast<std::uint8_t>(k)};
    sink = sink + evaluate_online(d, traj, mode, paths, limits, AxisLimits{}).design.min_type1_margin;
    sink = sink + evaluate_online(d, traj, mode, paths, limits, AxisLimits{}, nullptr, &trig).design.min_type1_margin;
    sink = sink + evaluate_online_scalar(d, traj, mode, paths, limits, AxisLimits{}).design.min_type1_margin;
  }
  EXPECT_EQ(test::g_allocations.load() - before, 0);
}

}  // namespace
}  // namespace pkmx
