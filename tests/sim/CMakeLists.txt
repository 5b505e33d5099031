# Tests of the physics twin (pkmx simulate, src/sim/), when MuJoCo was found.
if(NOT TARGET pkmx_sim)
  return()
endif()

# The MJCF writer against MuJoCo's compiler: masses, centres of mass and inertias read back from
# mjModel equal the design's; the loops close (<= 1e-9 m) at the keyframe and along the IK of a
# motion with moving axes.
pkmx_test(test_sim test_sim_unit.cpp)
target_link_libraries(test_sim PRIVATE pkmx_export mujoco::mujoco)
target_include_directories(test_sim PRIVATE ${PROJECT_SOURCE_DIR}/tests)

# End to end through the pkmx binary: offline and online designs exported and simulated
# (feedforward within the tolerance, PD, the check failing with wrong or scaled commands, damaged
# and foreign models, determinism).
add_test(NAME sim_simulate
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_simulate.py $<TARGET_FILE:pkmx>
                 ${CMAKE_CURRENT_BINARY_DIR}/work)
set_tests_properties(sim_simulate PROPERTIES TIMEOUT 180 LABELS sim)
