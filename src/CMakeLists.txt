# pkmx_core: the model, kinematics, dynamics and trajectories. Eigen, and Highway for the
# per-pose SIMD kernel: no files, threads, CGAL or HDF5 here.
add_library(pkmx_core
  core/model.cpp
  core/kinematics.cpp
  core/dynamics.cpp
  core/dynamics_lagrange.cpp
  core/trajectory.cpp
  core/evaluate.cpp
  core/pose_kernel.cpp
  core/axis_path.cpp
  core/simd_targets.cpp
  core/realtime.cpp
  core/buildable.cpp
)
target_include_directories(pkmx_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(pkmx_core PUBLIC Eigen3::Eigen PRIVATE pkmx_hwy pkmx_warnings pkmx_arch)
# The per-pose kernel must give the scalar route's bits on every target: no contraction into FMA.
set_source_files_properties(core/pose_kernel.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")

# pkmx_toml: how TOML values read in error messages, shared by every job-file reader.
add_library(pkmx_toml
  job/toml_text.cpp
)
target_include_directories(pkmx_toml PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(pkmx_toml PUBLIC PkgConfig::TOMLPLUSPLUS PRIVATE pkmx_warnings)

# pkmx_job: the job model and its TOML parser.
add_library(pkmx_job
  job/parse.cpp
  job/hash.cpp
  job/optimise_names.cpp
)
target_include_directories(pkmx_job PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(pkmx_job PUBLIC pkmx_core PRIVATE pkmx_machine pkmx_toml PkgConfig::TOMLPLUSPLUS pkmx_warnings)


# pkmx_engine: sweep enumeration, per-design evaluation, the oneTBB batch pipeline.
add_library(pkmx_engine
  engine/sweep.cpp
  engine/evaluate.cpp
  engine/explore.cpp
  engine/evaluate_kernel.cpp
  engine/online.cpp
  engine/online_kernel.cpp
  engine/buildable.cpp
  engine/online_gradient.cpp
  engine/buildable_tables.cpp
)
target_include_directories(pkmx_engine PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(pkmx_engine PUBLIC pkmx_core pkmx_job TBB::tbb pkmx_hwy PRIVATE pkmx_warnings pkmx_arch)
# The SIMD kernels must give the scalar route's bits on every target: no contraction into FMA.
set_source_files_properties(engine/evaluate_kernel.cpp engine/online_kernel.cpp engine/online_gradient.cpp
                            PROPERTIES COMPILE_OPTIONS
                            "-ffp-contract=off")
# The buildable tables' bound loop is vectorised only when sqrt need not set errno (the result of
# sqrt is the same either way).
set_source_files_properties(engine/buildable_tables.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno")

# pkmx_optimise: continuous optimisation (pagmo2, NLopt) over any Problem, and the design
# problem; no HDF5, CLI or CGAL here (workspace objectives come in through DesignExtension).
find_package(PkgConfig REQUIRED)
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt)
# pagmo's objects are built, evolved and destroyed in one unit, pagmo_bridge.cpp, compiled with
# libpagmo's Eigen allocation rule and without pkmx_arch (optimise/pagmo_bridge.hpp says why;
# tests/optimise/test_pagmo_bridge.cpp checks it).
add_library(pkmx_pagmo_bridge OBJECT optimise/pagmo_bridge.cpp)
target_include_directories(pkmx_pagmo_bridge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pkmx_pagmo_bridge PRIVATE pkmx_pagmo pkmx_warnings)
target_compile_definitions(pkmx_pagmo_bridge PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=${PKMX_PAGMO_EIGEN_MALLOC_ALREADY_ALIGNED}
                                                     EIGEN_MAX_ALIGN_BYTES=${PKMX_PAGMO_EIGEN_ALIGN_BYTES})
add_library(pkmx_optimise
  optimise/problem.cpp
  optimise/driver.cpp
  optimise/design_problem.cpp
  optimise/online_problem.cpp
  optimise/nlp.cpp
  optimise/online_nlp.cpp
  optimise/codesign.cpp
  $<TARGET_OBJECTS:pkmx_pagmo_bridge>
)
target_include_directories(pkmx_optimise PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(pkmx_optimise PUBLIC pkmx_engine PRIVATE pkmx_pagmo PkgConfig::NLOPT pkmx_warnings pkmx_arch)

add_subdirectory(export)
add_subdirectory(sim)

add_subdirectory(cli)
