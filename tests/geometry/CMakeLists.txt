# Tests of pkmx_geometry.
