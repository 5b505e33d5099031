# pkmx_storage: RAII HDF5 wrappers, the streaming table writer and reader.
add_library(pkmx_storage
  h5.cpp
  interrupt.cpp
)
target_include_directories(pkmx_storage PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(pkmx_storage PUBLIC pkmx_hdf5 PRIVATE pkmx_zlib pkmx_warnings)

# pkmx_results: the explore output layout (docs/hdf5-layout.md) on top of the HDF5 layer.
add_library(pkmx_results
  results.cpp
  checkpoint.cpp
  merge.cpp
)
target_include_directories(pkmx_results PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(pkmx_results PUBLIC pkmx_engine pkmx_storage PRIVATE pkmx_zlib pkmx_warnings)

# pkmx_optimise_results: the optimise output layout (docs/hdf5-layout.md) on top of the HDF5 layer.
add_library(pkmx_optimise_results
  optimise_output.cpp
  optimise_checkpoint.cpp
  online_read.cpp
)
target_include_directories(pkmx_optimise_results PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(pkmx_optimise_results PUBLIC pkmx_optimise pkmx_storage PRIVATE pkmx_zlib pkmx_warnings)
