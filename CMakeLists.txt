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
option(PKMX_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer (use its own build folder, e.g. build-asan; scripts/test-sanitize)" OFF)
option(PKMX_FUZZ "Build the libFuzzer targets (needs clang; scripts/fuzz)" OFF)

# ccache, with paths made relative to the source tree so clones and worktrees share one cache.
find_program(PKMX_CCACHE_PROGRAM ccache)
if(PKMX_CCACHE AND PKMX_CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} ${PKMX_CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} ${PKMX_CCACHE_PROGRAM})
endif()

# Sanitizers must cover every object file (libraries and tests alike), so they are global flags.
# Any report ends the process with an error (no recovery); suppressions, each with its reason,
# are in tests/sanitizers/ and are given to the tests by scripts/test-sanitize.
if(PKMX_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=address,undefined)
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
find_package(ZLIB REQUIRED)  # chunks encoded outside HDF5 (storage/h5.hpp encode_shuffle_deflate)
find_package(hwy REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPLUSPLUS REQUIRED IMPORTED_TARGET tomlplusplus)
find_package(Pagmo REQUIRED)

# Start-up time (docs/performance.md, "Start-up"): the pkmx executable links Debian's static
# HDF5 and pagmo archives where they exist. Shared, Debian's HDF5 pulls in libcurl, OpenSSL,
# Kerberos and ~30 more libraries for a network driver pkmx never uses, and libpagmo's static
# constructors fill the benchmark problems' tables (CEC 2013/2014 data) on every start: together
# about 80 ms of a run. From the archives the linker takes only the objects pkmx calls. The
# archives are not position independent, so only executables that set the target property
# PKMX_STATIC_DEPS get them (pkmx); libraries, tests and the Python module keep the shared
# libraries. Off under the sanitizers (their suppressions name the shared HDF5).
option(PKMX_STATIC_DEPS "Link the pkmx executable against the static HDF5, pagmo and Boost.Serialization archives where they exist (ignored under PKMX_SANITIZE / PKMX_FUZZ)" ON)
set(_pkmx_hdf5_static "")
set(_pkmx_pagmo_static "")
if(PKMX_STATIC_DEPS AND NOT PKMX_SANITIZE AND NOT PKMX_FUZZ)
  foreach(lib IN LISTS HDF5_C_LIBRARIES)
    if(lib MATCHES "/libhdf5(_serial)?\\.so$")
      string(REGEX REPLACE "\\.so$" ".a" _a "${lib}")
      if(EXISTS "${_a}")
        set(_pkmx_hdf5_static "${_a}")
      endif()
    endif()
  endforeach()
  find_library(PKMX_SZ_LIBRARY NAMES sz)
  find_library(PKMX_PAGMO_STATIC NAMES libpagmo.a)
  find_library(PKMX_BOOST_SERIALIZATION_STATIC NAMES libboost_serialization.a)
  if(PKMX_PAGMO_STATIC AND PKMX_BOOST_SERIALIZATION_STATIC)
    set(_pkmx_pagmo_static "${PKMX_PAGMO_STATIC};${PKMX_BOOST_SERIALIZATION_STATIC}")
  endif()
endif()
set(_pkmx_static "$<BOOL:$<TARGET_PROPERTY:PKMX_STATIC_DEPS>>")
# pkmx_hdf5 / pkmx_pagmo: HDF5::HDF5 / Pagmo::pagmo, or their archives for a PKMX_STATIC_DEPS target.
add_library(pkmx_hdf5 INTERFACE)
add_library(pkmx_pagmo INTERFACE)
if(_pkmx_hdf5_static AND PKMX_SZ_LIBRARY)
  target_include_directories(pkmx_hdf5 INTERFACE ${HDF5_INCLUDE_DIRS})
  target_compile_definitions(pkmx_hdf5 INTERFACE ${HDF5_DEFINITIONS})
  target_link_libraries(pkmx_hdf5 INTERFACE "$<${_pkmx_static}:${_pkmx_hdf5_static};${PKMX_SZ_LIBRARY};ZLIB::ZLIB;m;dl>"
                                            "$<$<NOT:${_pkmx_static}>:HDF5::HDF5>")
  message(STATUS "pkmx: the pkmx executable links HDF5 statically (${_pkmx_hdf5_static})")
else()
  target_link_libraries(pkmx_hdf5 INTERFACE HDF5::HDF5)
endif()
if(_pkmx_pagmo_static)
  get_target_property(_pagmo_includes Pagmo::pagmo INTERFACE_INCLUDE_DIRECTORIES)
  if(_pagmo_includes)
    target_include_directories(pkmx_pagmo INTERFACE ${_pagmo_includes})
  endif()
  target_link_libraries(pkmx_pagmo INTERFACE "$<${_pkmx_static}:${_pkmx_pagmo_static};Boost::boost;Eigen3::Eigen;TBB::tbb;Threads::Threads>"
                                             "$<$<NOT:${_pkmx_static}>:Pagmo::pagmo>")
  message(STATUS "pkmx: the pkmx executable links pagmo statically (${PKMX_PAGMO_STATIC})")
else()
  target_link_libraries(pkmx_pagmo INTERFACE Pagmo::pagmo)
endif()

if(PKMX_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PKMX_FUZZ needs clang (CC=clang-14 CXX=clang++-14; scripts/fuzz)")
  endif()
  # Coverage for libFuzzer and ASan + UBSan in every object. toml++ is compiled header-only into
  # pkmx's own objects (Debian's package builds it as a shared library, which the fuzzer cannot
  # see into: 3 coverage points instead of the parser's thousands).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=address,undefined)
  set_target_properties(PkgConfig::TOMLPLUSPLUS PROPERTIES INTERFACE_COMPILE_OPTIONS "-DTOML_HEADER_ONLY=1"
                        INTERFACE_LINK_LIBRARIES "" INTERFACE_LINK_OPTIONS "")
endif()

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
if(PKMX_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
