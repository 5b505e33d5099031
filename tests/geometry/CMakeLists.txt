# Tests of pkmx_geometry (exact workspaces, orientation ranges, containment, singularity-free
# regions) and, with PKMX_BUILD_BENCHMARKS, the workspace benchmark.
pkmx_test(test_geometry test_workspace.cpp test_workspace_filter.cpp test_ranges.cpp test_singularity_free.cpp)
target_link_libraries(test_geometry PRIVATE pkmx_geometry pkmx_core)

if(PKMX_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_geometry bench_geometry.cpp)
  target_link_libraries(bench_geometry PRIVATE pkmx_geometry pkmx_core benchmark::benchmark pkmx_warnings)
endif()
