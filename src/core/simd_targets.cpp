#include "core/simd_targets.hpp"

#include <hwy/detect_targets.h>

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

namespace pkmx::simd {

#if defined(__x86_64__) || defined(__i386__)
namespace {

// CPUID bit `bit` of register ECX of `leaf` (F16C: leaf 1, bit 29; LZCNT: leaf 0x80000001,
// bit 5), for the extensions clang's __builtin_cpu_supports has no name for. Neither needs
// register state of its own beyond AVX's, which __builtin_cpu_supports("avx") checks.
bool cpuid_ecx(unsigned leaf, unsigned bit) {
  unsigned a = 0, b = 0, c = 0, d = 0;
  return __get_cpuid(leaf, &a, &b, &c, &d) != 0 && ((c >> bit) & 1u) != 0;
}

}  // namespace
#endif

std::int64_t detect_targets() {
  std::int64_t targets = HWY_SCALAR;
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();
  // Each target needs the previous one's extensions too.
  if (!(__builtin_cpu_supports("sse2") && __builtin_cpu_supports("ssse3"))) return targets;
  targets |= HWY_SSSE3;
  if (!(__builtin_cpu_supports("sse4.1") && __builtin_cpu_supports("sse4.2") && __builtin_cpu_supports("pclmul") &&
        __builtin_cpu_supports("aes"))) {
    return targets;
  }
  targets |= HWY_SSE4;
  if (!(__builtin_cpu_supports("avx") && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("bmi") &&
        __builtin_cpu_supports("bmi2") && __builtin_cpu_supports("fma") && cpuid_ecx(1, 29) &&
        cpuid_ecx(0x80000001u, 5))) {
    return targets;
  }
  targets |= HWY_AVX2;
  if (!(__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
        __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw"))) {
    return targets;
  }
  targets |= HWY_AVX3;
#endif
  return targets;
}

}  // namespace pkmx::simd
