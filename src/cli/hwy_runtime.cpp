// Highway's run-time dispatch state for the pkmx executable, in place of Debian's libhwy.so.
//
// pkmx uses Highway's header-only operations and its HWY_EXPORT / HWY_DYNAMIC_DISPATCH tables;
// of the shared library those need only hwy::SupportedTargets() and hwy::GetChosenTarget().
// Debian's libhwy 1.0.3 also carries nanobenchmark's static constructor, which measures the
// timer's resolution on every start (hwy::platform::TimerResolution): 3-5 ms of each pkmx run
// on the project's VM, with the library's loading about a third of the process start-up
// (docs/performance.md, "Start-up"). The two functions below are what the library does for
// them: the CPU's targets (pkmx::simd::detect_targets, checked against libhwy's own answer by
// the tests, which link libhwy.so) and the one ChosenTarget of the process, which Highway's
// header updates on the first dispatch. Linked only into the pkmx executable, never next to
// libhwy.so (CMakeLists.txt, PKMX_STATIC_DEPS).
#include <hwy/targets.h>

#include "core/simd_targets.hpp"

namespace hwy {

int64_t SupportedTargets() {
  static const int64_t targets = pkmx::simd::detect_targets();
  return targets;
}

ChosenTarget& GetChosenTarget() {
  static ChosenTarget chosen;  // constant-initialised: no guard, no constructor at start-up
  return chosen;
}

}  // namespace hwy
