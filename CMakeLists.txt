cmake_minimum_required(VERSION 3.25)
project(dbp VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Depth-difference-image bin picking (DBP) grasp planner")

option(DBP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DBP_BUILD_BENCHMARKS "Build the Google Benchmark programs in tests/benchmark" ON)
option(DBP_BUILD_TOOLS "Build the command-line tools (dbp)" ON)
option(DBP_BUILD_SIM "Build the Bullet validation world (sim/)" ON)
option(DBP_BUILD_PYTHON "Build the Python package dbp (pybind11) in python/" ON)
option(DBP_BUILD_ANN "Build the ANN baseline (Method::kAnn, dbp-train) with LibTorch (Debian: libtorch-dev)" OFF)
option(DBP_BUILD_FUZZERS "Build the libFuzzer targets in tests/fuzz (Clang only; implies ASan + UBSan)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_RUNTIME_OUTPUT_DIRECTORY)
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endif()

include(GNUInstallDirs)
include(cmake/DbpWarnings.cmake)
include(cmake/DbpSanitizers.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
find_package(yaml-cpp REQUIRED)
if(DBP_BUILD_ANN)
  find_package(Torch REQUIRED)
endif()

add_subdirectory(lib)

if(DBP_BUILD_TOOLS)
  find_package(CLI11 REQUIRED)
  add_subdirectory(tools)
endif()

if(DBP_BUILD_SIM AND EXISTS ${PROJECT_SOURCE_DIR}/sim/CMakeLists.txt)
  add_subdirectory(sim)
endif()

if(DBP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(DBP_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(DBP_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
