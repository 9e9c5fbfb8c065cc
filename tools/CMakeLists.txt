add_executable(dbp_cli dbp_main.cpp)
set_target_properties(dbp_cli PROPERTIES OUTPUT_NAME dbp)
target_link_libraries(dbp_cli PRIVATE dbp::dbp CLI11::CLI11 opencv_imgcodecs)
target_compile_definitions(dbp_cli PRIVATE DBP_VERSION="${PROJECT_VERSION}"
  DBP_DEFAULT_ANN_MODEL="${PROJECT_SOURCE_DIR}/fixtures/models/ann-v1.dbpann")
dbp_set_warnings(dbp_cli)
install(TARGETS dbp_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# dbp-train: the ANN baseline's training (ann_train.h); only with the network.
if(DBP_BUILD_ANN)
  add_executable(dbp_train dbp_train_main.cpp)
  set_target_properties(dbp_train PROPERTIES OUTPUT_NAME dbp-train)
  target_link_libraries(dbp_train PRIVATE dbp::dbp CLI11::CLI11 opencv_imgproc)
  dbp_set_warnings(dbp_train)
  install(TARGETS dbp_train RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
