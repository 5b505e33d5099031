add_executable(pkmx
  main.cpp
  inspect.cpp
  explore.cpp
  summary.cpp
  merge.cpp
  workspace.cpp
  workspace_extension.cpp
  export.cpp
)

target_include_directories(pkmx PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(pkmx PRIVATE pkmx_core pkmx_job pkmx_engine pkmx_results pkmx_geometry pkmx_export CLI11::CLI11
                                   nlohmann_json::nlohmann_json pkmx_warnings)
