#pragma once
// The SIMD targets this CPU and its operating system support, as Highway's target bits.
#include <cstdint>

namespace pkmx::simd {

/// HWY_SCALAR, and each of HWY_SSSE3, HWY_SSE4, HWY_AVX2, HWY_AVX3 (and HWY_AVX3_DL where it is
/// compiled: PKMX_NATIVE on a CPU that has it) whose every instruction-set
/// extension (the list Highway 1.0 compiles that target with, HWY_TARGET_STR in
/// hwy/ops/set_macros-inl.h, and the ones its own run-time check adds) the CPU has and the
/// operating system saves the registers of (__builtin_cpu_supports checks XCR0 for the AVX
/// and AVX-512 states; F16C and LZCNT, which clang's builtin has no names for, by CPUID). Only the targets pkmx compiles are reported. Equal to
/// hwy::SupportedTargets() without test overrides (tests/core/test_pose_kernel.cpp).
std::int64_t detect_targets();

}  // namespace pkmx::simd
