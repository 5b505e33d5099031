// Proves the per-pose evaluation allocates nothing: the global operator new is counted.
#include <gtest/gtest.h>

#include "core/evaluate.hpp"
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

}  // namespace
}  // namespace pkmx
