# pkmx_geometry: exact workspaces with CGAL (ring intersections as circular-arc polygons, exact
# areas, point location), orientation ranges, trajectory containment and singularity-free
# regions. CGAL stays inside workspace.cpp and ring_filter.cpp (interval numbers only); the
# public headers use plain doubles.
find_package(CGAL REQUIRED)
# GMP and MPFR from their archives for the pkmx executable (start-up: the top-level CMakeLists.txt).
get_target_property(_cgal_target CGAL::CGAL ALIASED_TARGET)
if(NOT _cgal_target)
  set(_cgal_target CGAL::CGAL)
endif()
get_target_property(_cgal_libraries ${_cgal_target} INTERFACE_LINK_LIBRARIES)
if(_cgal_libraries)
  pkmx_static_or_shared(_cgal_libraries "${_cgal_libraries}")
  set_target_properties(${_cgal_target} PROPERTIES INTERFACE_LINK_LIBRARIES "${_cgal_libraries}")
endif()

add_library(pkmx_geometry
  workspace.cpp
  ring_filter.cpp
  rings.cpp
  singularity_free.cpp
  metrics.cpp
)
target_include_directories(pkmx_geometry PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
target_link_libraries(pkmx_geometry PUBLIC pkmx_core PRIVATE CGAL::CGAL pkmx_warnings pkmx_arch)
