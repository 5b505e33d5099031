# pkmx_storage: RAII HDF5 wrappers, the streaming table writer and reader.
add_library(pkmx_storage
  h5.cpp
)
target_include_directories(pkmx_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pkmx_storage PUBLIC HDF5::HDF5 PRIVATE pkmx_warnings)
