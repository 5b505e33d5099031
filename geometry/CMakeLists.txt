# pkmx_geometry: exact workspaces with CGAL. Placeholder target until its sources land.
add_library(pkmx_geometry INTERFACE)
