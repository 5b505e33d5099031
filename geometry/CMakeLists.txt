# pkmx_geometry: exact workspaces with CGAL (ring intersections as circular-arc polygons, exact
# areas, point location), orientation ranges, trajectory containment and singularity-free
# regions. CGAL stays inside workspace.cpp and ring_filter.cpp (interval numbers only); the
# public headers use plain doubles.
find_package(CGAL REQUIRED)

add_library(pkmx_geometry
  workspace.cpp
  ring_filter.cpp
  rings.cpp
  singularity_free.cpp
  metrics.cpp
)
target_include_directories(pkmx_geometry PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pkmx_geometry PUBLIC pkmx_core PRIVATE CGAL::CGAL pkmx_warnings pkmx_arch)
