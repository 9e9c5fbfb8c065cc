add_library(dbp
  src/types.cpp
  src/filter.cpp
  src/dbscan.cpp
  src/candidates.cpp
  src/ddi.cpp
  src/gmm.cpp
  src/evaluate.cpp
  src/refine.cpp
  src/baselines.cpp
  src/planner.cpp
  src/footprint.cpp
  src/dbp_plus.cpp
  src/io.cpp
  src/config.cpp
  src/json.cpp
  src/overlay.cpp
  src/ann.cpp
  src/ann_plan.cpp
  src/ann_dataset.cpp
)
# The ANN baseline's network needs LibTorch; without it a stub says the build has none.
if(DBP_BUILD_ANN)
  target_sources(dbp PRIVATE src/ann_net.cpp src/ann_train.cpp)
  target_include_directories(dbp SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
  target_link_libraries(dbp PRIVATE ${TORCH_LIBRARIES})
else()
  target_sources(dbp PRIVATE src/ann_stub.cpp)
endif()
add_library(dbp::dbp ALIAS dbp)
target_compile_features(dbp PUBLIC cxx_std_17)
target_include_directories(dbp PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(dbp
  PUBLIC Eigen3::Eigen opencv_core opencv_imgproc nlohmann_json::nlohmann_json
  PRIVATE opencv_imgcodecs yaml-cpp)
set_target_properties(dbp PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME dbp)
dbp_set_warnings(dbp)

include(CMakePackageConfigHelpers)
install(TARGETS dbp EXPORT dbpTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/dbp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT dbpTargets NAMESPACE dbp:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/dbp)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/dbpConfig.cmake.in
  ${PROJECT_BINARY_DIR}/dbpConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/dbp)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/dbpConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${PROJECT_BINARY_DIR}/dbpConfig.cmake ${PROJECT_BINARY_DIR}/dbpConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/dbp)

# The GMM kernels, DBP+'s rounding of the closing lines' steps and the footprint check's row test
# are also compiled for AVX-512F, which brings FMA instructions; without contraction every target
# rounds each product and sum alike, so all of them give the same fits, pixels and rows.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_property(SOURCE src/gmm.cpp src/dbp_plus.cpp src/footprint.cpp APPEND PROPERTY
               COMPILE_OPTIONS -ffp-contract=off)
endif()
