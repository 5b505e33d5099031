#pragma once
// The end of a test that forced every Highway dispatch target in turn
// (hwy::SetSupportedTargetsForTest): back to the CPU's own targets, the names of those compared
// in the test's report (property "targets") and on stdout, and on x86 at least two of them
// (the baseline and a wider one), so that the comparison compared something.
#include <gtest/gtest.h>
#include <hwy/targets.h>

#include <algorithm>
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
  // Two where two are compiled and supported (the portable build: the baseline and a wider one);
  // a PKMX_NATIVE build compiles only its baseline target and those above it.
  const auto available = static_cast<std::size_t>(__builtin_popcountll(static_cast<unsigned long long>(
      HWY_TARGETS & hwy::SupportedTargets())));
  EXPECT_GE(compared.size(), std::min<std::size_t>(2, available)) << all;
  EXPECT_GE(compared.size(), 1u) << all;
#endif
}

}  // namespace pkmx::test
