# The Bullet validation world (double precision). Never mix with the single-precision libraries:
# it links cleanly and crashes at run time (tests/sim/precision_test.cpp pins it).
find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet-float64)
pkg_check_modules(URDFDOM REQUIRED IMPORTED_TARGET urdfdom)
find_package(embree 3 REQUIRED)

add_library(dbpsim
  src/world.cpp
  src/separation_cache.cpp
  src/catalogue.cpp
  src/mesh.cpp
  src/scenario.cpp
  src/camera.cpp
  src/noise.cpp
  src/gripper.cpp
  src/trial.cpp
  src/grasp_bench.cpp
  src/oracle.cpp
  src/round.cpp
  src/failure_memory.cpp
  src/planner_gripper.cpp
  src/external.cpp
  src/experiment.cpp
  src/records.cpp
  src/summary.cpp
  src/sweep_files.cpp
  src/plots.cpp
  src/dataset.cpp
)
add_library(dbp::sim ALIAS dbpsim)
target_compile_features(dbpsim PUBLIC cxx_std_17)
target_include_directories(dbpsim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dbpsim
  PUBLIC dbp::dbp PkgConfig::BULLET
  PRIVATE embree PkgConfig::URDFDOM yaml-cpp opencv_imgcodecs opencv_imgproc)
target_compile_definitions(dbpsim PUBLIC DBP_ROBOTS_DIR="${PROJECT_SOURCE_DIR}/robots"
                                         DBP_SCENARIOS_DIR="${PROJECT_SOURCE_DIR}/fixtures/scenarios"
                                 PRIVATE DBP_MODELS_DIR="${PROJECT_SOURCE_DIR}/fixtures/models")
dbp_set_warnings(dbpsim)

if(DBP_BUILD_TOOLS)
  add_executable(dbp_sim_cli tools/dbp_sim_main.cpp tools/trial_command.cpp tools/run_command.cpp
                             tools/external_command.cpp tools/dataset_command.cpp)
  target_include_directories(dbp_sim_cli PRIVATE ${PROJECT_SOURCE_DIR}/tools)
  set_target_properties(dbp_sim_cli PROPERTIES OUTPUT_NAME dbp-sim)
  target_link_libraries(dbp_sim_cli PRIVATE dbp::sim CLI11::CLI11 opencv_imgcodecs yaml-cpp)
  target_compile_definitions(dbp_sim_cli PRIVATE DBP_VERSION="${PROJECT_VERSION}")
  dbp_set_warnings(dbp_sim_cli)
endif()
