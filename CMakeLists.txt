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
# Objects with debug information (the sanitizer and fuzz builds' -g1) name their compilation
# folder, so ccache would hash the working folder and no other clone could hit: the folder is
# mapped to "." in the debug information (-fdebug-prefix-map) and left out of the hash.
find_program(PKMX_CCACHE_PROGRAM ccache)
if(PKMX_CCACHE AND PKMX_CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(_pkmx_ccache ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} CCACHE_NOHASHDIR=1 ${PKMX_CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${_pkmx_ccache})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${_pkmx_ccache})
  add_compile_options(-fdebug-prefix-map=${CMAKE_SOURCE_DIR}=.)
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
# PKMX_NATIVE: every object for this machine's CPU (tests, benchmarks and the Python module too,
# so that they see the same Highway target set as the libraries). Highway 1.0.3 needs
# HWY_WANT_AVX3_DL where the native baseline is AVX3_DL (an Ice Lake or newer x86): its own
# test of the baseline names an undefined macro, so without the opt-in the best baseline is
# left out of the dynamic targets and detect_targets.h stops with "#error Logic error".
# -ffp-contract=off everywhere: the scalar routes must keep giving the SIMD kernels' bits
# (docs/performance.md, "PKMX_NATIVE").
if(PKMX_NATIVE)
  add_compile_options(-march=native -ffp-contract=off)
  add_compile_definitions(HWY_WANT_AVX3_DL=1)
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
# libpagmo's Eigen allocation rule, which src/optimise/pagmo_bridge.cpp is compiled with.
include(cmake/PagmoEigenRule.cmake)
pkmx_probe_pagmo_eigen_rule()

# Start-up time (docs/performance.md, "Start-up"): the pkmx executable links Debian's static
# archives where they exist, and no libhwy.so. Shared, Debian's HDF5 pulls in libcurl, OpenSSL,
# Kerberos and ~30 more libraries for a network driver pkmx never uses, and libpagmo's static
# constructors fill the benchmark problems' tables (CEC 2013/2014 data) on every start: together
# about 80 ms of a run. From the archives the linker takes only the objects pkmx calls; GMP,
# MPFR, zlib and libaec come static too (each shared library costs its loading and relocation,
# 0.3-1 ms apiece on the project's VM). Debian's libhwy.so runs a timer calibration on every
# start (3-5 ms); pkmx carries the two functions of it that Highway's dispatch needs instead
# (src/cli/hwy_runtime.cpp). The archives are not position independent, so only executables
# that set the target property PKMX_STATIC_DEPS get them (pkmx); libraries, tests and the Python
# module keep the shared libraries. Off under the sanitizers (their suppressions name the shared
# HDF5).
option(PKMX_STATIC_DEPS "Link the pkmx executable against the static HDF5, pagmo, Boost.Serialization, GMP, MPFR, zlib and libaec archives where they exist, and without libhwy.so (ignored under PKMX_SANITIZE / PKMX_FUZZ)" ON)
set(PKMX_STATIC_ENABLED OFF)
if(PKMX_STATIC_DEPS AND NOT PKMX_SANITIZE AND NOT PKMX_FUZZ)
  set(PKMX_STATIC_ENABLED ON)
endif()
set(_pkmx_static "$<BOOL:$<TARGET_PROPERTY:PKMX_STATIC_DEPS>>")
# pkmx_static_or_shared(OUT lib...): each library path libX.so becomes "libX.a for a
# PKMX_STATIC_DEPS target, libX.so otherwise" where libX.a exists; other items pass unchanged.
function(pkmx_static_or_shared out)
  set(result "")
  foreach(lib IN LISTS ARGN)
    set(item "${lib}")
    if(PKMX_STATIC_ENABLED AND lib MATCHES "^/.*\\.so$")
      string(REGEX REPLACE "\\.so$" ".a" archive "${lib}")
      if(EXISTS "${archive}")
        set(item "$<IF:${_pkmx_static},${archive},${lib}>")
      endif()
    endif()
    list(APPEND result "${item}")
  endforeach()
  set(${out} "${result}" PARENT_SCOPE)
endfunction()

set(_pkmx_hdf5_static "")
set(_pkmx_pagmo_static "")
if(PKMX_STATIC_ENABLED)
  foreach(lib IN LISTS HDF5_C_LIBRARIES)
    if(lib MATCHES "/libhdf5(_serial)?\\.so$")
      string(REGEX REPLACE "\\.so$" ".a" _a "${lib}")
      if(EXISTS "${_a}")
        set(_pkmx_hdf5_static "${_a}")
      endif()
    endif()
  endforeach()
  find_library(PKMX_SZ_LIBRARY NAMES sz)
  find_library(PKMX_AEC_LIBRARY NAMES aec)
  find_library(PKMX_PAGMO_STATIC NAMES libpagmo.a)
  find_library(PKMX_BOOST_SERIALIZATION_STATIC NAMES libboost_serialization.a)
  if(PKMX_PAGMO_STATIC AND PKMX_BOOST_SERIALIZATION_STATIC)
    set(_pkmx_pagmo_static "${PKMX_PAGMO_STATIC};${PKMX_BOOST_SERIALIZATION_STATIC}")
  endif()
endif()
# pkmx_zlib: ZLIB::ZLIB, or its archive for a PKMX_STATIC_DEPS target.
add_library(pkmx_zlib INTERFACE)
get_target_property(_zlib_location ZLIB::ZLIB LOCATION)
pkmx_static_or_shared(_zlib "${_zlib_location}")
target_include_directories(pkmx_zlib INTERFACE ${ZLIB_INCLUDE_DIRS})
target_link_libraries(pkmx_zlib INTERFACE ${_zlib})
# pkmx_hdf5 / pkmx_pagmo: HDF5::HDF5 / Pagmo::pagmo, or their archives for a PKMX_STATIC_DEPS target.
add_library(pkmx_hdf5 INTERFACE)
add_library(pkmx_pagmo INTERFACE)
if(_pkmx_hdf5_static AND PKMX_SZ_LIBRARY AND PKMX_AEC_LIBRARY)
  pkmx_static_or_shared(_sz "${PKMX_SZ_LIBRARY}")
  pkmx_static_or_shared(_aec "${PKMX_AEC_LIBRARY}")
  target_include_directories(pkmx_hdf5 INTERFACE ${HDF5_INCLUDE_DIRS})
  target_compile_definitions(pkmx_hdf5 INTERFACE ${HDF5_DEFINITIONS})
  target_link_libraries(pkmx_hdf5 INTERFACE "$<${_pkmx_static}:${_pkmx_hdf5_static};${_sz};${_aec};pkmx_zlib;m;dl>"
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
# pkmx_hwy: Highway's headers, and libhwy.so for every target but a PKMX_STATIC_DEPS one, which
# links src/cli/hwy_runtime.cpp instead.
add_library(pkmx_hwy INTERFACE)
target_include_directories(pkmx_hwy INTERFACE $<TARGET_PROPERTY:hwy::hwy,INTERFACE_INCLUDE_DIRECTORIES>)
target_compile_definitions(pkmx_hwy INTERFACE $<TARGET_PROPERTY:hwy::hwy,INTERFACE_COMPILE_DEFINITIONS>)
if(PKMX_STATIC_ENABLED)
  target_link_libraries(pkmx_hwy INTERFACE "$<$<NOT:${_pkmx_static}>:hwy::hwy>")
else()
  target_link_libraries(pkmx_hwy INTERFACE hwy::hwy)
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

# cmake --install, the CMake package pkmx::*, pkg-config, the .deb (cmake/pkmxInstall.cmake).
include(cmake/pkmxInstall.cmake)
