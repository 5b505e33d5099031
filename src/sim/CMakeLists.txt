# pkmx_sim: the physics twin behind `pkmx simulate` (sim/simulate.hpp, docs/simulation.md), the
# only library that links MuJoCo (Debian's libmujoco-dev). Without MuJoCo it is not built and
# `pkmx simulate` says so (exit code 1).
find_package(mujoco CONFIG QUIET)
if(mujoco_FOUND)
  # Debian's mujoco::mujoco (2.2.2) lists /usr/include/libqhull_r/, which only libqhull-dev
  # provides and which the headers pkmx uses do not need; CMake refuses a missing one, so keep
  # the directories that exist.
  get_target_property(_mujoco_include mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
  set(_mujoco_keep "")
  foreach(_dir IN LISTS _mujoco_include)
    if(EXISTS "${_dir}")
      list(APPEND _mujoco_keep "${_dir}")
    endif()
  endforeach()
  # Global, so that the tests (tests/sim) link it too.
  set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_mujoco_keep}" IMPORTED_GLOBAL TRUE)
  add_library(pkmx_sim
    simulate.cpp
  )
  target_include_directories(pkmx_sim PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(pkmx_sim PUBLIC pkmx_export PRIVATE mujoco::mujoco pkmx_warnings)
  set(PKMX_HAVE_MUJOCO ON PARENT_SCOPE)
  message(STATUS "pkmx: pkmx simulate links MuJoCo ${mujoco_VERSION}")
else()
  set(PKMX_HAVE_MUJOCO OFF PARENT_SCOPE)
  message(STATUS "pkmx: MuJoCo not found (libmujoco-dev): pkmx simulate is left out")
endif()
