# The Debian package: `cpack -G DEB` in the build folder (scripts/package) writes
# pkmx_<version>_<arch>.deb with everything `cmake --install` installs, under /usr. Depends: what
# dpkg-shlibdeps finds the ELF files (bin/pkmx, the Python extension) need, plus the Python
# packages of pkmx-report and of the pkmx module. The -dev packages that the headers and the CMake
# package need are Suggests (a controller linking only pkmx::core needs libeigen3-dev and
# libhwy-dev).
set(CPACK_PACKAGE_NAME pkmx)
set(CPACK_PACKAGE_VENDOR "pkmx")
set(CPACK_PACKAGE_CONTACT "pkmx maintainers <pkmx@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "design-space explorer for planar 3RRR and (P)RRR parallel manipulators")
set(CPACK_PACKAGE_DESCRIPTION "pkmx evaluates grids and continuous searches of designs of planar parallel
manipulators (3RRR and its kinematically redundant variants with linear axes): inverse kinematics,
singularity margins and inverse dynamics of every design along a trajectory, into self-describing HDF5.
It installs the pkmx command, pkmx-report (HTML report), the pkmx Python module, the C++ libraries
with their CMake package and a real-time-safe inverse-dynamics API for controllers.")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)  # the prefix CPACK_SET_DESTDIR installs to
# CMAKE_INSTALL_PREFIX is /usr while the package's files are staged (DESTDIR), so the Python
# package goes to Debian's lib/python3/dist-packages (cmake/pkmxInstall.cmake).
set(CPACK_SET_DESTDIR ON)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # pkmx_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(_pkmx_python_depends "python3-numpy, python3-h5py, python3-matplotlib, python3-pil")
if(DEFINED PKMX_PYTHON_VERSION_MAJOR AND DEFINED PKMX_PYTHON_VERSION_MINOR)
  math(EXPR _pkmx_python_next "${PKMX_PYTHON_VERSION_MINOR} + 1")
  # The extension module is built for this interpreter's ABI.
  set(_pkmx_python_depends "python3 (>= ${PKMX_PYTHON_VERSION_MAJOR}.${PKMX_PYTHON_VERSION_MINOR}), python3 (<< ${PKMX_PYTHON_VERSION_MAJOR}.${_pkmx_python_next}), ${_pkmx_python_depends}")
else()
  set(_pkmx_python_depends "python3 (>= 3.11), ${_pkmx_python_depends}")
endif()
set(CPACK_DEBIAN_PACKAGE_DEPENDS "${_pkmx_python_depends}")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "libeigen3-dev, libhwy-dev, libtbb-dev, libhdf5-dev, libcgal-dev, libpagmo-dev, libtomlplusplus-dev, libnlopt-cxx-dev, pkg-config, cmake")
set(CPACK_GENERATOR DEB)
set(CPACK_SOURCE_GENERATOR "")
include(CPack)
