# Integration test against a real single-node Slurm: Debian's slurmctld/slurmd on 127.0.0.1,
# started and stopped by the script itself (tests/slurm/run_slurm_test.sh). Skipped (77) where
# Slurm cannot be installed or the test is not run as root.
add_test(NAME slurm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_slurm_test.sh $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
set_tests_properties(slurm PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77)
