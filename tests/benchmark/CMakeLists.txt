find_package(benchmark REQUIRED)

# dbp_add_benchmark(<name> <source>...): a Google Benchmark program in build/bin, also registered
# as a tiny ctest smoke run (label "benchmark-smoke") so it cannot rot.
function(dbp_add_benchmark name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE dbp::dbp benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE DBP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             DBP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  dbp_set_warnings(${name})
  add_test(NAME ${name}.smoke COMMAND ${name} --benchmark_min_time=0.001)
  set_tests_properties(${name}.smoke PROPERTIES LABELS "benchmark-smoke" TIMEOUT 300)
endfunction()

dbp_add_benchmark(planner_benchmark planner_benchmark.cpp)
dbp_add_benchmark(clustering_benchmark clustering_benchmark.cpp)
dbp_add_benchmark(evaluator_benchmark evaluator_benchmark.cpp)
if(DBP_BUILD_ANN)
  dbp_add_benchmark(ann_benchmark ann_benchmark.cpp)
endif()

if(DBP_BUILD_SIM AND TARGET dbp::sim)
  dbp_add_benchmark(sim_benchmark sim_benchmark.cpp)
  target_link_libraries(sim_benchmark PRIVATE dbp::sim)
  dbp_add_benchmark(trial_benchmark trial_benchmark.cpp)
  target_link_libraries(trial_benchmark PRIVATE dbp::sim)
endif()
