# A controller's feedforward from an installed pkmx: not part of pkmx's own build.
#   cmake -S examples/feedforward -B ff -DCMAKE_PREFIX_PATH=/opt/pkmx && cmake --build ff
#   ff/feedforward EXPORT_DIR          (EXPORT_DIR: written by `pkmx export`)
cmake_minimum_required(VERSION 3.22)
project(pkmx_feedforward LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The core alone: the model and its real-time API need only Eigen and Highway besides pkmx.
find_package(pkmx 0.1 REQUIRED COMPONENTS core)
find_package(nlohmann_json 3 REQUIRED)  # to read machine.json

add_executable(feedforward feedforward.cpp)
target_link_libraries(feedforward PRIVATE pkmx::core nlohmann_json::nlohmann_json)
