find_package(benchmark REQUIRED)

# dbp_add_benchmark(<name> <source>... [SMOKE_ARGS <arg>...]): a Google Benchmark program in
# build/bin, also registered as a tiny ctest smoke run (label "benchmark-smoke") so it cannot rot;
# SMOKE_ARGS are added to the smoke run's command line (a filter that leaves out the slowest cases).
function(dbp_add_benchmark name)
  cmake_parse_arguments(PARSE_ARGV 1 BM "" "" "SMOKE_ARGS")
  add_executable(${name} ${BM_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE dbp::dbp benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE DBP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             DBP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  dbp_set_warnings(${name})
  add_test(NAME ${name}.smoke COMMAND ${name} --benchmark_min_time=0.001 ${BM_SMOKE_ARGS})
  set_tests_properties(${name}.smoke PROPERTIES LABELS "benchmark-smoke" TIMEOUT 300)
endfunction()

dbp_add_benchmark(planner_benchmark planner_benchmark.cpp)
dbp_add_benchmark(clustering_benchmark clustering_benchmark.cpp)
dbp_add_benchmark(evaluator_benchmark evaluator_benchmark.cpp)
if(DBP_BUILD_ANN)
  dbp_add_benchmark(ann_benchmark ann_benchmark.cpp)
endif()

if(DBP_BUILD_SIM AND TARGET dbp::sim)
  # The multi-hull mesh bin takes about a minute per case: left out of the smoke runs.
  dbp_add_benchmark(sim_benchmark sim_benchmark.cpp SMOKE_ARGS --benchmark_filter=-mesh_bin)
  target_link_libraries(sim_benchmark PRIVATE dbp::sim)
  dbp_add_benchmark(trial_benchmark trial_benchmark.cpp)
  target_link_libraries(trial_benchmark PRIVATE dbp::sim)
  dbp_add_benchmark(physics_benchmark physics_benchmark.cpp SMOKE_ARGS --benchmark_filter=-mesh_bin)
  target_link_libraries(physics_benchmark PRIVATE dbp::sim)
endif()
