# The Eigen allocation rule of Debian's libpagmo (src/optimise/pagmo_bridge.hpp says why it
# matters): Eigen's choice of EIGEN_MALLOC_ALREADY_ALIGNED and EIGEN_MAX_ALIGN_BYTES for a
# unit compiled as the distribution compiles its libraries: this compiler, the architecture's
# baseline (no -march), no sanitizer. Read by preprocessing a two-line probe with nothing but
# Eigen's include path, so neither CMAKE_CXX_FLAGS nor PKMX_NATIVE / PKMX_SANITIZE can leak in.
# Sets PKMX_PAGMO_EIGEN_MALLOC_ALREADY_ALIGNED (0/1) and PKMX_PAGMO_EIGEN_ALIGN_BYTES.
function(pkmx_probe_pagmo_eigen_rule)
  get_target_property(_eigen_includes Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  set(_dir "${CMAKE_BINARY_DIR}/pagmo_eigen_rule")
  file(MAKE_DIRECTORY "${_dir}")
  file(WRITE "${_dir}/probe.cpp" "#include <Eigen/Core>\nPKMX_EIGEN_RULE EIGEN_MALLOC_ALREADY_ALIGNED EIGEN_MAX_ALIGN_BYTES\n")
  set(_flags "")
  foreach(_inc IN LISTS _eigen_includes)
    list(APPEND _flags "-I${_inc}")
  endforeach()
  execute_process(COMMAND "${CMAKE_CXX_COMPILER}" -std=c++17 ${_flags} -E "${_dir}/probe.cpp"
                  OUTPUT_VARIABLE _out ERROR_VARIABLE _err RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0 OR NOT _out MATCHES "PKMX_EIGEN_RULE ([01]) ([0-9]+)")
    message(FATAL_ERROR "pkmx: could not read Eigen's allocation rule for libpagmo (${_rc}): ${_err}")
  endif()
  set(PKMX_PAGMO_EIGEN_MALLOC_ALREADY_ALIGNED "${CMAKE_MATCH_1}" PARENT_SCOPE)
  set(PKMX_PAGMO_EIGEN_ALIGN_BYTES "${CMAKE_MATCH_2}" PARENT_SCOPE)
  message(STATUS "pkmx: libpagmo's Eigen rule: malloc already aligned ${CMAKE_MATCH_1}, alignment ${CMAKE_MATCH_2} bytes")
endfunction()
