# pkmx_python: the `pkmx` Python package in build/python/pkmx (the extension _pkmx, __init__.py and
# the .pyi stub). Thin bindings over the libraries the CLI links (pkmx_app); docs/python.md.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)  # Debian's, with python3-numpy and python3-h5py
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG REQUIRED)

set(PKMX_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/pkmx)
pybind11_add_module(pkmx_python MODULE NO_EXTRAS pkmx_module.cpp)  # no LTO: quick links
set_target_properties(pkmx_python PROPERTIES OUTPUT_NAME _pkmx LIBRARY_OUTPUT_DIRECTORY ${PKMX_PYTHON_DIR})
target_include_directories(pkmx_python PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(pkmx_python PRIVATE pkmx_app TBB::tbb pkmx_warnings)

foreach(f __init__.py __init__.pyi py.typed)
  configure_file(pkmx/${f} ${PKMX_PYTHON_DIR}/${f} COPYONLY)
endforeach()
set(PKMX_PYTHON_PATH ${PROJECT_BINARY_DIR}/python PARENT_SCOPE)
set(PKMX_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
# The interpreter's version, for the .deb's python3 dependency (cmake/pkmxPackage.cmake).
set(PKMX_PYTHON_VERSION_MAJOR ${Python3_VERSION_MAJOR} PARENT_SCOPE)
set(PKMX_PYTHON_VERSION_MINOR ${Python3_VERSION_MINOR} PARENT_SCOPE)
