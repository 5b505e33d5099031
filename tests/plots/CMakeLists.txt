# The plotting scripts (scripts/plot, scripts/report) end to end on a small job. Needs Debian's
# python3-h5py, python3-numpy and python3-matplotlib for /usr/bin/python3.
add_test(NAME plots_report
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_report.py
                 $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
set_tests_properties(plots_report PROPERTIES TIMEOUT 120 PROCESSORS 2)

# scripts/report on a pkmx optimise output (convergence and Pareto-front figures).
add_test(NAME plots_optimise
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_optimise_report.py
                 $<TARGET_FILE:pkmx> ${PROJECT_SOURCE_DIR})
set_tests_properties(plots_optimise PROPERTIES TIMEOUT 180)
