#include "core/simd_targets.hpp"

#include <hwy/detect_targets.h>

namespace pkmx::simd {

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
        __builtin_cpu_supports("bmi2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("f16c") &&
        __builtin_cpu_supports("lzcnt"))) {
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
