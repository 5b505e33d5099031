# Installation, the CMake package, pkg-config, the Python package, the man page and the .deb
# (issue #23; README "Installing, the Debian package, and pkmx as a library"; docs/library.md). Included at the end of the top-level
# CMakeLists.txt, after every target exists.
#
#   cmake --install build [--prefix P]      P/bin/pkmx, P/bin/pkmx-report, P/include/pkmx/...,
#                                           P/lib/cmake/pkmx, P/lib/pkgconfig/pkmx.pc, P/share/...
#   cd build && cpack -G DEB                pkmx_<version>_amd64.deb (scripts/package)
#
# Nothing installed holds a path of the source or build tree, and every path between installed
# files is relative ($ORIGIN, ${pcfiledir}, the config's own folder), so a moved prefix works.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(PKMX_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/pkmx" CACHE STRING
    "Where pkmxConfig.cmake is installed, relative to the prefix")
set(PKMX_INSTALL_HEADERDIR "${CMAKE_INSTALL_INCLUDEDIR}/pkmx")
set(PKMX_INSTALL_DATADIR "${CMAKE_INSTALL_DATADIR}/pkmx")

# ---- libraries and headers -------------------------------------------------------------------
# The layers' libraries, exported as pkmx::<layer>. The helper targets they link (privately, which
# for static archives still reaches the consumer's link line) travel with them.
set(_pkmx_layers
  core job engine geometry storage optimise results optimise_results  # the public layers
  toml machine hdf5 zlib pagmo hwy warnings arch)                        # what they link
set(_pkmx_export_targets "")
foreach(layer IN LISTS _pkmx_layers)
  set_target_properties(pkmx_${layer} PROPERTIES EXPORT_NAME ${layer})
  list(APPEND _pkmx_export_targets pkmx_${layer})
endforeach()
# The layers' headers keep their spelling: "core/model.hpp" with -I<prefix>/include/pkmx, and the
# generated "pkmx/version.hpp" with -I<prefix>/include.
foreach(layer core job engine geometry storage optimise results optimise_results)
  target_include_directories(pkmx_${layer} INTERFACE
    $<INSTALL_INTERFACE:${PKMX_INSTALL_HEADERDIR}> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endforeach()

install(TARGETS ${_pkmx_export_targets} EXPORT pkmxTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
foreach(dir core job engine optimise)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/src/${dir}/ DESTINATION ${PKMX_INSTALL_HEADERDIR}/${dir} COMPONENT dev
          FILES_MATCHING PATTERN "*.hpp" PATTERN "*.hxx")
endforeach()
foreach(dir storage geometry)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir}/ DESTINATION ${PKMX_INSTALL_HEADERDIR}/${dir} COMPONENT dev
          FILES_MATCHING PATTERN "*.hpp" PATTERN "*.hxx")
endforeach()
install(FILES ${PROJECT_BINARY_DIR}/generated/pkmx/version.hpp DESTINATION ${PKMX_INSTALL_HEADERDIR} COMPONENT dev)

install(EXPORT pkmxTargets NAMESPACE pkmx:: DESTINATION ${PKMX_INSTALL_CMAKEDIR} COMPONENT dev)
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/pkmxConfig.cmake.in
  ${PROJECT_BINARY_DIR}/cmake/pkmxConfig.cmake INSTALL_DESTINATION ${PKMX_INSTALL_CMAKEDIR})
# 0.x: a minor version may change the API.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/cmake/pkmxConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/cmake/pkmxConfig.cmake ${PROJECT_BINARY_DIR}/cmake/pkmxConfigVersion.cmake
        DESTINATION ${PKMX_INSTALL_CMAKEDIR} COMPONENT dev)

# pkg-config, for the core only (the model a controller links). ${pcfiledir}: relocatable.
file(RELATIVE_PATH _pkmx_pc_to_prefix "/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/prefix")
string(REGEX REPLACE "/$" "" _pkmx_pc_to_prefix "${_pkmx_pc_to_prefix}")
configure_file(${CMAKE_CURRENT_LIST_DIR}/pkmx.pc.in ${PROJECT_BINARY_DIR}/cmake/pkmx.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/cmake/pkmx.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)

# ---- the command line ------------------------------------------------------------------------
# Relative RPATH: the executable finds a shared build of the libraries (BUILD_SHARED_LIBS) beside
# itself wherever the prefix goes; with the default static libraries it needs none of pkmx's.
file(RELATIVE_PATH _pkmx_bin_to_lib "/prefix/${CMAKE_INSTALL_BINDIR}" "/prefix/${CMAKE_INSTALL_LIBDIR}")
set_target_properties(pkmx PROPERTIES INSTALL_RPATH "$ORIGIN/${_pkmx_bin_to_lib}")
install(TARGETS pkmx RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tool)

# pkmx-report: scripts/report for an installed pkmx, the plotting package in share/pkmx.
file(RELATIVE_PATH PKMX_REPORT_TO_DATA "/prefix/${CMAKE_INSTALL_BINDIR}" "/prefix/${PKMX_INSTALL_DATADIR}")
configure_file(${CMAKE_CURRENT_LIST_DIR}/pkmx-report.in ${PROJECT_BINARY_DIR}/cmake/pkmx-report @ONLY)
install(PROGRAMS ${PROJECT_BINARY_DIR}/cmake/pkmx-report DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tool)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/scripts/pkmxplot DESTINATION ${PKMX_INSTALL_DATADIR} COMPONENT tool
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/jobs/ DESTINATION ${PKMX_INSTALL_DATADIR}/jobs COMPONENT tool)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/schemas/ DESTINATION ${PKMX_INSTALL_DATADIR}/schemas COMPONENT tool)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/examples/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples COMPONENT dev
        PATTERN "build" EXCLUDE PATTERN "__pycache__" EXCLUDE)
install(FILES ${PROJECT_SOURCE_DIR}/docs/library.md ${PROJECT_SOURCE_DIR}/docs/python.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT dev)

# Bash completion, and the man page: help2man over `pkmx --help` and every subcommand's --help
# (cmake/pkmxMan.cmake); without help2man there is no man page (a configure-time warning).
install(FILES ${PROJECT_SOURCE_DIR}/scripts/bash-completion/pkmx
        DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions COMPONENT tool)
find_program(PKMX_HELP2MAN help2man)
if(PKMX_HELP2MAN)
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/man/pkmx.1
    COMMAND ${CMAKE_COMMAND} -DPKMX=$<TARGET_FILE:pkmx> -DVERSION=${PROJECT_VERSION} -DHELP2MAN=${PKMX_HELP2MAN}
            -DOUT=${PROJECT_BINARY_DIR}/man/pkmx.1 -P ${CMAKE_CURRENT_LIST_DIR}/pkmxMan.cmake
    DEPENDS pkmx ${CMAKE_CURRENT_LIST_DIR}/pkmxMan.cmake VERBATIM)
  add_custom_target(pkmx_man ALL DEPENDS ${PROJECT_BINARY_DIR}/man/pkmx.1)
  install(FILES ${PROJECT_BINARY_DIR}/man/pkmx.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1 COMPONENT tool)
else()
  message(WARNING "pkmx: help2man not found: no man page is installed (scripts/setup installs it)")
endif()

# ---- the Python package ----------------------------------------------------------------------
# Into the folder Debian's python3 searches for the prefix: lib/python3/dist-packages under /usr
# (the .deb), lib/python3.X/dist-packages elsewhere (/usr/local's; for any other prefix it is the
# folder to put on PYTHONPATH). Both come from the interpreter's sysconfig; the choice is made at
# install time, for the prefix actually installed to. PKMX_INSTALL_PYTHONDIR overrides both.
if(TARGET pkmx_python)
  set(PKMX_INSTALL_PYTHONDIR "" CACHE STRING
      "Where the pkmx Python package goes, relative to the prefix (empty: the interpreter's folder for the prefix)")
  execute_process(
    COMMAND ${PKMX_PYTHON_EXECUTABLE} -c [=[
import sysconfig
schemes = sysconfig.get_scheme_names()
def rel(scheme, base):
    path = sysconfig.get_path("purelib", scheme, vars={"base": base, "platbase": base})
    return path[len(base) + 1:] if path.startswith(base + "/") else ""
system = rel("deb_system", "/usr") if "deb_system" in schemes else rel("posix_prefix", "/usr")
local = rel("posix_local", "/usr") if "posix_local" in schemes else rel("posix_prefix", "/usr")
if local.startswith("local/"):
    local = local[len("local/"):]
print(system + ";" + local)
]=]
    OUTPUT_VARIABLE _pkmx_pydirs OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _pkmx_pyrc)
  list(LENGTH _pkmx_pydirs _n)
  if(NOT _pkmx_pyrc EQUAL 0 OR NOT _n EQUAL 2)
    message(FATAL_ERROR "pkmx: cannot ask ${PKMX_PYTHON_EXECUTABLE} for its package folders; set PKMX_INSTALL_PYTHONDIR")
  endif()
  list(GET _pkmx_pydirs 0 PKMX_PYTHONDIR_SYSTEM)
  list(GET _pkmx_pydirs 1 PKMX_PYTHONDIR_OTHER)
  install(CODE "
    if(NOT \"${PKMX_INSTALL_PYTHONDIR}\" STREQUAL \"\")
      set(_pkmx_pydir \"${PKMX_INSTALL_PYTHONDIR}\")
    elseif(CMAKE_INSTALL_PREFIX STREQUAL \"/usr\")
      set(_pkmx_pydir \"${PKMX_PYTHONDIR_SYSTEM}\")
    else()
      set(_pkmx_pydir \"${PKMX_PYTHONDIR_OTHER}\")
    endif()" COMPONENT python)
  install(TARGETS pkmx_python LIBRARY DESTINATION "\${_pkmx_pydir}/pkmx" COMPONENT python)
  install(FILES ${PROJECT_SOURCE_DIR}/python/pkmx/__init__.py ${PROJECT_SOURCE_DIR}/python/pkmx/__init__.pyi
                ${PROJECT_SOURCE_DIR}/python/pkmx/py.typed
          DESTINATION "\${_pkmx_pydir}/pkmx" COMPONENT python)
endif()

include(${CMAKE_CURRENT_LIST_DIR}/pkmxPackage.cmake)
