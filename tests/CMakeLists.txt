find_package(GTest REQUIRED)
include(GoogleTest)

function(pkmx_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main pkmx_warnings)
  target_compile_definitions(${name} PRIVATE PKMX_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
                                             PKMX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # tests/support/route_bits.hpp: which routes agree bit for bit (portable) or to a tolerance (native).
  if(PKMX_NATIVE)
    target_compile_definitions(${name} PRIVATE PKMX_NATIVE_BUILD=1)
  endif()
  # Labelled by executable, so that a run can pick whole binaries (scripts/test-sanitize).
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${name})
endfunction()

pkmx_test(test_core core/test_model.cpp core/test_kinematics.cpp core/test_dynamics.cpp
          core/test_reference.cpp core/test_moving_axes.cpp core/test_pose_kernel.cpp)
target_link_libraries(test_core PRIVATE pkmx_core nlohmann_json::nlohmann_json hwy::hwy)
pkmx_test(test_buildable core/test_buildable.cpp engine/test_buildable_tables.cpp optimise/test_buildable_study.cpp)
target_link_libraries(test_buildable PRIVATE pkmx_engine pkmx_optimise)

pkmx_test(test_no_alloc core/test_no_alloc.cpp)
target_link_libraries(test_no_alloc PRIVATE pkmx_core pkmx_engine)
target_include_directories(test_no_alloc PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

# The real-time API (core/realtime.hpp): its own executable, for the counting operator new.
pkmx_test(test_realtime core/test_realtime.cpp)
target_link_libraries(test_realtime PRIVATE pkmx_core)
target_include_directories(test_realtime PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

pkmx_test(test_trajectory core/test_trajectory.cpp)
target_link_libraries(test_trajectory PRIVATE pkmx_core)

pkmx_test(test_axis_path core/test_axis_path.cpp)
target_link_libraries(test_axis_path PRIVATE pkmx_core hwy::hwy)

pkmx_test(test_lagrange core/test_lagrange.cpp)
target_link_libraries(test_lagrange PRIVATE pkmx_core)

pkmx_test(test_job job/test_parse.cpp job/test_toml_text.cpp)
target_link_libraries(test_job PRIVATE pkmx_job pkmx_toml)

pkmx_test(test_storage storage/test_h5.cpp)
target_link_libraries(test_storage PRIVATE pkmx_storage)

pkmx_test(test_results storage/test_results.cpp)
target_link_libraries(test_results PRIVATE pkmx_results)

if(PKMX_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_core bench/bench_core.cpp)
  target_link_libraries(bench_core PRIVATE pkmx_core benchmark::benchmark pkmx_warnings)
  target_include_directories(bench_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_executable(bench_engine bench/bench_engine.cpp)
  target_link_libraries(bench_engine PRIVATE pkmx_engine benchmark::benchmark pkmx_warnings)
  target_compile_definitions(bench_engine PRIVATE PKMX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_executable(bench_optimise bench/bench_optimise.cpp)
  target_link_libraries(bench_optimise PRIVATE pkmx_optimise benchmark::benchmark pkmx_warnings)
  target_compile_definitions(bench_optimise PRIVATE PKMX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_executable(bench_gradient bench/bench_gradient.cpp)
  target_link_libraries(bench_gradient PRIVATE pkmx_optimise benchmark::benchmark pkmx_warnings)
  add_executable(bench_online bench/bench_online.cpp)
  target_link_libraries(bench_online PRIVATE pkmx_optimise pkmx_warnings)
  target_compile_definitions(bench_online PRIVATE PKMX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

pkmx_test(test_engine engine/test_engine.cpp engine/test_online.cpp)
target_link_libraries(test_engine PRIVATE pkmx_engine pkmx_job)

pkmx_test(test_online_gradient engine/test_online_gradient.cpp)
target_link_libraries(test_online_gradient PRIVATE pkmx_engine)

pkmx_test(test_online_nlp optimise/test_online_nlp.cpp)
target_link_libraries(test_online_nlp PRIVATE pkmx_optimise)

pkmx_test(test_optimise optimise/test_optimise.cpp optimise/test_online_problem.cpp)
target_link_libraries(test_optimise PRIVATE pkmx_optimise)
target_sources(test_optimise PRIVATE optimise/test_pagmo_bridge.cpp)
target_compile_definitions(test_optimise PRIVATE PKMX_PAGMO_EIGEN_MALLOC_ALREADY_ALIGNED=${PKMX_PAGMO_EIGEN_MALLOC_ALREADY_ALIGNED}
                                                 PKMX_PAGMO_EIGEN_ALIGN_BYTES=${PKMX_PAGMO_EIGEN_ALIGN_BYTES})

add_subdirectory(geometry)
add_subdirectory(export)
add_subdirectory(sim)
add_subdirectory(plots)
add_subdirectory(slurm)

# End-to-end tests of the command line (Debian's python3 with python3-h5py).
add_test(NAME cli COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.py $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
add_test(NAME cli_buildable_off COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_buildable_off.py $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli PROPERTIES TIMEOUT 900)

# The Python module against the command line (python/, docs/python.md).
if(TARGET pkmx_python)
  add_test(NAME python COMMAND ${PKMX_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_python.py
                               $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
  # RUN_SERIAL: the CPU-versus-wall-time check needs the cores to itself.
  set_tests_properties(python PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE ENVIRONMENT "PYTHONPATH=${PKMX_PYTHON_PATH}")
  if(PKMX_NATIVE)
    set_property(TEST python APPEND PROPERTY ENVIRONMENT "PKMX_NATIVE_BUILD=1")  # route_bits.hpp
  endif()
  if(PKMX_SANITIZE)
    # Debian's python3 is not instrumented: the module's ASan runtime must be the process's first
    # library (LD_PRELOAD), or it refuses to start. Leak checking off for this test only: the
    # interpreter leaves its own objects to the process exit by design, and every stack of the
    # module's allocations passes through it, so no suppression could keep pkmx's leaks checked;
    # those are checked by the C++ tests of the same code. UBSan and ASan's other checks stay on.
    # libstdc++ is preloaded beside it: ASan resolves its __cxa_throw interceptor when it starts,
    # and python3 does not link libstdc++, so without it the module's first C++ exception ends
    # the process ("CHECK failed: ... real___cxa_throw != 0").
    set(_preload "")
    foreach(_runtime libasan.so libstdc++.so)
      execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=${_runtime} OUTPUT_VARIABLE _path
                      OUTPUT_STRIP_TRAILING_WHITESPACE)
      if(NOT IS_ABSOLUTE "${_path}" OR NOT EXISTS "${_path}")
        message(FATAL_ERROR "pkmx: PKMX_SANITIZE: the compiler names no ${_runtime} (${_path}) for the python test")
      endif()
      file(REAL_PATH "${_path}" _path)
      string(APPEND _preload " ${_path}")
    endforeach()
    string(STRIP "${_preload}" _preload)
    set_property(TEST python APPEND PROPERTY ENVIRONMENT "LD_PRELOAD=${_preload}")
    set_property(TEST python APPEND PROPERTY ENVIRONMENT_MODIFICATION "ASAN_OPTIONS=string_append::detect_leaks=0")
  endif()
endif()

add_test(NAME cli_optimise COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_optimise.py $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_optimise PROPERTIES TIMEOUT 300)
# The online stage of pkmx optimise (strategy = "online"): limits at every sample, the offline
# start, --threads, summary, shards and merge, on a small job.
add_test(NAME cli_online COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_online.py $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_online PROPERTIES TIMEOUT 300)
# Faults from outside through the binary: a full disk (RLIMIT_FSIZE) during explore, merge and
# export, damaged input files for every reader, two runs on one output.
add_test(NAME cli_faults COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_faults.py $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_faults PROPERTIES TIMEOUT 300)

# Under the sanitizers (PKMX_SANITIZE, scripts/test-sanitize) everything runs several times
# slower: the end-to-end tests get their own, longer timeouts.
if(PKMX_SANITIZE)
  foreach(dir ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/export ${CMAKE_CURRENT_SOURCE_DIR}/plots
              ${CMAKE_CURRENT_SOURCE_DIR}/geometry)
    get_property(dir_tests DIRECTORY ${dir} PROPERTY TESTS)
    foreach(t ${dir_tests})
      get_test_property(${t} TIMEOUT timeout)
      if(timeout)
        math(EXPR timeout "${timeout} * 6")
        set_tests_properties(${t} PROPERTIES TIMEOUT ${timeout})
      endif()
    endforeach()
  endforeach()
endif()

# Installed like a tool and a library (issue #23): cmake --install into a temporary prefix, used
# from outside the tree (CLI, pkmx-report, import pkmx, examples/feedforward against the prefix),
# no build or source path installed, the prefix moved. And the .deb (skipped without dpkg-deb).
# Not in the sanitizer and fuzz builds: a consumer built against their instrumented libraries
# would need their flags too, and what is installed is the Release build.
if(NOT PKMX_SANITIZE AND NOT PKMX_FUZZ)
  add_test(NAME install COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.py
                                ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${PROJECT_VERSION})
  set_tests_properties(install PROPERTIES TIMEOUT 600)
  add_test(NAME install_deb COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/install/test_deb.py
                                    ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${PROJECT_VERSION})
  set_tests_properties(install_deb PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
endif()
