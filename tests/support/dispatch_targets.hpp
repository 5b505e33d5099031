#pragma once
// The end of a test that forced every Highway dispatch target in turn
// (hwy::SetSupportedTargetsForTest): back to the CPU's own targets, the names of those compared
// in the test's report (property "targets") and on stdout, and on x86 at least two of them
// (the baseline and a wider one), so that the comparison compared something.
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <cstdio>
#include <set>
#include <string>

namespace pkmx::test {

inline void end_of_forced_targets(const std::set<std::string>& compared) {
  hwy::SetSupportedTargetsForTest(0);
  std::string all;
  for (const std::string& t : compared) all += t + " ";
  ::testing::Test::RecordProperty("targets", all);
  std::printf("dispatch targets compared: %s\n", all.c_str());
#if HWY_ARCH_X86
  EXPECT_GE(compared.size(), 2u) << all;
#endif
}

}  // namespace pkmx::test
