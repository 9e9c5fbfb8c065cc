add_executable(dbp_cli dbp_main.cpp)
set_target_properties(dbp_cli PROPERTIES OUTPUT_NAME dbp)
target_link_libraries(dbp_cli PRIVATE dbp::dbp CLI11::CLI11 opencv_imgcodecs)
target_compile_definitions(dbp_cli PRIVATE DBP_VERSION="${PROJECT_VERSION}"
  DBP_DEFAULT_ANN_MODEL="${PROJECT_SOURCE_DIR}/fixtures/models/ann-v1.dbpann")
dbp_set_warnings(dbp_cli)
install(TARGETS dbp_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
