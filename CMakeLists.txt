cmake_minimum_required(VERSION 3.22)
project(pkmx VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PKMX_BUILD_TESTS "Build the unit and integration tests" ON)
option(PKMX_BUILD_BENCHMARKS "Build the Google Benchmark executables" ON)
option(PKMX_CCACHE "Compile through ccache when it is installed" ON)
option(PKMX_BUILD_PYTHON "Build the pkmx Python module (pybind11) into build/python/pkmx" ON)
option(PKMX_NATIVE "Optimise for this machine's CPU (-march=native); results stay portable only off" OFF)

# ccache, with paths made relative to the source tree so clones and worktrees share one cache.
find_program(PKMX_CCACHE_PROGRAM ccache)
if(PKMX_CCACHE AND PKMX_CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} ${PKMX_CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} ${PKMX_CCACHE_PROGRAM})
endif()

# Warnings and machine flags travel in INTERFACE targets, not in global flags.
add_library(pkmx_warnings INTERFACE)
target_compile_options(pkmx_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
add_library(pkmx_arch INTERFACE)
# Every library is position independent so that the Python module can link the CLI's libraries;
# no semantic interposition keeps the code as fast as without -fPIC (calls stay direct and inlinable).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(pkmx_arch INTERFACE -fno-semantic-interposition)
endif()
if(PKMX_NATIVE)
  target_compile_options(pkmx_arch INTERFACE -march=native)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(hwy REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPLUSPLUS REQUIRED IMPORTED_TARGET tomlplusplus)

configure_file(src/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/pkmx/version.hpp @ONLY)

add_subdirectory(storage)
add_subdirectory(geometry)
add_subdirectory(src)
if(PKMX_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(PKMX_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
