# pkmx_app: the subcommands as library functions (app.hpp), shared by the pkmx executable and the
# Python module (python/).
add_library(pkmx_app
  common.cpp
  inspect.cpp
  explore.cpp
  summary.cpp
  merge.cpp
  workspace.cpp
  workspace_extension.cpp
  export.cpp
  optimise.cpp
  optimise_app.cpp
  simulate.cpp
)
target_include_directories(pkmx_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(pkmx_app PUBLIC pkmx_core pkmx_job pkmx_engine pkmx_results pkmx_optimise_results pkmx_geometry pkmx_export CLI11::CLI11
                                      nlohmann_json::nlohmann_json PRIVATE pkmx_warnings)
# pkmx simulate: MuJoCo through pkmx_sim, when it was found (src/sim/CMakeLists.txt).
if(TARGET pkmx_sim)
  target_link_libraries(pkmx_app PRIVATE pkmx_sim)
  set_source_files_properties(simulate.cpp PROPERTIES COMPILE_DEFINITIONS PKMX_HAVE_MUJOCO=1)
endif()

# pkmx: a thin dispatcher over pkmx_app.
add_executable(pkmx main.cpp)
target_include_directories(pkmx PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(pkmx PRIVATE pkmx_app pkmx_warnings)
# Static archives and no libhwy.so for this executable (start-up time; the top-level CMakeLists.txt).
set_target_properties(pkmx PROPERTIES PKMX_STATIC_DEPS ON)
if(PKMX_STATIC_ENABLED)
  target_sources(pkmx PRIVATE hwy_runtime.cpp)
  target_link_libraries(pkmx PRIVATE pkmx_hwy)
endif()
