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

#if HWY_TARGETS & HWY_AVX3_DL
// AVX3_DL's extensions beyond AVX3 (HWY_TARGET_STR: vpclmulqdq, avx512vbmi, avx512vbmi2, vaes,
// avxvnni, avx512bitalg, avx512vpopcntdq), by CPUID leaf 7: sub-leaf 0's ECX bits 1, 6, 9, 10,
// 12, 14, and sub-leaf 1's EAX bit 4 (AVX-VNNI). Their register state is AVX-512's, which
// __builtin_cpu_supports("avx512f") has checked.
bool avx3_dl_extensions() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (__get_cpuid_count(7, 0, &a, &b, &c, &d) == 0) return false;
  constexpr unsigned ecx_bits = (1u << 1) | (1u << 6) | (1u << 9) | (1u << 10) | (1u << 12) | (1u << 14);
  if ((c & ecx_bits) != ecx_bits) return false;
  if (__get_cpuid_count(7, 1, &a, &b, &c, &d) == 0) return false;
  return ((a >> 4) & 1u) != 0;
}
#endif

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
#if HWY_TARGETS & HWY_AVX3_DL
  // Compiled only where the build asks for it (PKMX_NATIVE on a CPU that has it: CMakeLists.txt).
  if (avx3_dl_extensions()) targets |= HWY_AVX3_DL;
#endif
#endif
  return targets;
}

}  // namespace pkmx::simd
