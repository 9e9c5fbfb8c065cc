# Simulation tests. Each links the sim library; fixtures come from tests/fixture.h.
dbp_add_test(sim_precision_test precision_test.cpp LIBS dbp::sim)
dbp_add_test(sim_world_test world_test.cpp LIBS dbp::sim)
dbp_add_test(sim_separation_cache_test separation_cache_test.cpp LIBS dbp::sim)
target_include_directories(sim_separation_cache_test PRIVATE ${PROJECT_SOURCE_DIR}/sim/src)
dbp_add_test(sim_scenario_test scenario_test.cpp LIBS dbp::sim)
dbp_add_test(sim_mesh_test mesh_test.cpp LIBS dbp::sim)
dbp_add_test(sim_camera_test camera_test.cpp LIBS dbp::sim)
dbp_add_test(sim_urdf_test urdf_test.cpp LIBS dbp::sim)
dbp_add_test(sim_gripper_test gripper_test.cpp LIBS dbp::sim)
dbp_add_test(sim_trial_test trial_test.cpp LIBS dbp::sim)
dbp_add_test(sim_oracle_test oracle_test.cpp LIBS dbp::sim)
dbp_add_test(sim_failure_memory_test failure_memory_test.cpp LIBS dbp::sim)
dbp_add_test(sim_round_test round_test.cpp LIBS dbp::sim)
dbp_add_test(sim_robustness_test robustness_test.cpp LIBS dbp::sim)
dbp_add_test(sim_experiment_test experiment_test.cpp LIBS dbp::sim opencv_imgcodecs)
dbp_add_test(sim_external_test external_test.cpp LIBS dbp::sim)
dbp_add_test(sim_dataset_test dataset_test.cpp LIBS dbp::sim)
# Grasp success as a gate (default run) and the seed sweeps (label stress, not in the default run).
dbp_add_test(sim_threshold_test threshold_test.cpp LIBS dbp::sim)
dbp_add_test(sim_stress_test stress_test.cpp LIBS dbp::sim LABELS stress)

# The bundled gripper URDF must pass urdfdom's own checker (liburdfdom-tools), when installed.
find_program(DBP_CHECK_URDF check_urdf)
if(DBP_CHECK_URDF)
  add_test(NAME sim_check_urdf COMMAND ${DBP_CHECK_URDF} ${PROJECT_SOURCE_DIR}/robots/dbp_2f85.urdf)
  set_tests_properties(sim_check_urdf PROPERTIES LABELS unit
                       PASS_REGULAR_EXPRESSION "Successfully Parsed XML")
endif()

# round_test also runs `dbp-sim trial` end to end.
if(TARGET dbp_sim_cli)
  add_dependencies(sim_round_test dbp_sim_cli)
  target_compile_definitions(sim_round_test PRIVATE DBP_SIM_CLI_PATH="$<TARGET_FILE:dbp_sim_cli>")
endif()

# experiment_test runs `dbp plan` as an external planner; cli_test runs the dbp-sim binary.
if(TARGET dbp_cli)
  add_dependencies(sim_experiment_test dbp_cli)
  target_compile_definitions(sim_experiment_test PRIVATE DBP_CLI_PATH="$<TARGET_FILE:dbp_cli>")
endif()
if(TARGET dbp_sim_cli)
  dbp_add_test(sim_cli_test cli_test.cpp LIBS dbp::sim opencv_imgcodecs)
  add_dependencies(sim_cli_test dbp_sim_cli)
  target_compile_definitions(sim_cli_test PRIVATE DBP_SIM_CLI_PATH="$<TARGET_FILE:dbp_sim_cli>")
endif()
