# pkmx_export: the machine-config emitter. Placeholder target until its sources land.
add_library(pkmx_export INTERFACE)
