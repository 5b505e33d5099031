#include <gtest/gtest.h>

#include "core/model.hpp"

namespace pkmx {
namespace {

TEST(WorkingMode, ParsesAndPrintsEveryMode) {
  int count = 0;
  for (const WorkingMode m : all_working_modes()) {
    const auto back = WorkingMode::parse(m.to_string());
    ASSERT_TRUE(back.has_value());
    EXPECT_EQ(*back, m);
    ++count;
  }
  EXPECT_EQ(count, 8);
  const WorkingMode m = *WorkingMode::parse("+-+");
  EXPECT_EQ(m.sign(0), +1);
  EXPECT_EQ(m.sign(1), -1);
  EXPECT_EQ(m.sign(2), +1);
  EXPECT_EQ(WorkingMode::from_signs(1, -1, 1), m);
}

TEST(WorkingMode, RejectsMalformedText) {
  EXPECT_FALSE(WorkingMode::parse("++").has_value());
  EXPECT_FALSE(WorkingMode::parse("++++").has_value());
  EXPECT_FALSE(WorkingMode::parse("+0+").has_value());
  EXPECT_FALSE(WorkingMode::parse("all").has_value());
}

TEST(Leg, CrankInertiaUsesParallelAxisTheoremAndRotor) {
  Leg leg;
  leg.crank_length = 2.0;
  leg.crank = {3.0, 0.25, 0.1};
  leg.rotor_inertia = 0.01;
  EXPECT_DOUBLE_EQ(leg.crank_inertia_about_base(), 0.1 + 3.0 * 0.25 + 0.01);
  EXPECT_DOUBLE_EQ(bar_inertia(1.2, 1.0), 0.1);
}

TEST(Leg, BaseMovesAlongRail) {
  Leg leg;
  leg.base0 = {1.0, 2.0};
  leg.rail = {0.6, 0.8};
  leg.offset = -0.5;
  EXPECT_TRUE(leg.base().isApprox(Vec2(0.7, 1.6)));
}

}  // namespace
}  // namespace pkmx
