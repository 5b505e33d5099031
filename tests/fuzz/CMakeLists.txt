# libFuzzer targets (PKMX_FUZZ, clang only; scripts/fuzz). The whole build is instrumented for
# coverage and ASan + UBSan (top-level CMakeLists), toml++ included, header-only.
foreach(target fuzz_job fuzz_results)
  add_executable(${target} ${target}.cpp)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_job PRIVATE pkmx_job)
target_link_libraries(fuzz_results PRIVATE pkmx_results pkmx_storage pkmx_job)
target_compile_definitions(fuzz_results PRIVATE PKMX_FUZZ_BASE="${CMAKE_CURRENT_SOURCE_DIR}/base/explore.h5")
