# pkmx_machine: the optional [machine] section of a job file (docs/machine-config.md). toml++ only,
# so that the job parser (pkmx_job) can validate the section without a dependency cycle.
add_library(pkmx_machine
  machine_limits.cpp
)
target_include_directories(pkmx_machine PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>)
target_link_libraries(pkmx_machine PUBLIC PkgConfig::TOMLPLUSPLUS PRIVATE pkmx_toml pkmx_warnings)

# pkmx_export: the machine-config emitter behind `pkmx export` (export/export.hpp).
add_library(pkmx_export
  sha256.cpp
  joint_trajectory.cpp
  files.cpp
  mjcf.cpp
  export.cpp
  check.cpp
)
target_include_directories(pkmx_export PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src> PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(pkmx_export
  PUBLIC pkmx_core pkmx_job pkmx_engine pkmx_results pkmx_optimise_results pkmx_machine nlohmann_json::nlohmann_json
  PRIVATE pkmx_warnings pkmx_arch)
