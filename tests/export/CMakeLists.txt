# Tests of the machine-config emitter (pkmx export).
# Unit tests: SHA-256 (FIPS 180-2 vectors), unwrapping, the [machine] section, verification and
# refusals, and one export through the library.
pkmx_test(test_export test_export_unit.cpp)
target_link_libraries(test_export PRIVATE pkmx_export pkmx_results)

# Round trips through the pkmx binary, read back with independent parsers and models (Debian's
# python3 with python3-numpy, python3-h5py, python3-yaml and python3-jsonschema). Each test
# explores tests/export/small_job.toml into its own folder (well under a second).
foreach(group RoundTrip Rate Formats Shard Refusals Check)
  string(TOLOWER ${group} lower)
  add_test(NAME export_${lower}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_export.py $<TARGET_FILE:pkmx>
                   ${CMAKE_CURRENT_BINARY_DIR}/work_${lower} ${group})
  set_tests_properties(export_${lower} PROPERTIES TIMEOUT 60 LABELS export)
endforeach()

# Online designs (the linear axes move during the motion): `pkmx optimise` of online_job.toml,
# exported and checked with an independent B-spline, FK and a Newton-Euler balance with the
# carriages; each axis refusal; inconsistent files (h5py) refused.
add_test(NAME export_online
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_export_online.py $<TARGET_FILE:pkmx>
                 ${CMAKE_CURRENT_BINARY_DIR}/work_online)
set_tests_properties(export_online PROPERTIES TIMEOUT 120 LABELS export)
