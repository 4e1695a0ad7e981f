# Test doubles and helpers shared by the test binaries.
find_package(CURL REQUIRED)
hivt_add_proto_library(reflection_proto
  ROOT ${CMAKE_CURRENT_SOURCE_DIR}/proto
  PROTOS grpc/reflection/v1alpha/reflection.proto)

add_library(hivt_test_support STATIC server_process.cc)
add_library(hivt::test_support ALIAS hivt_test_support)
target_include_directories(hivt_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(hivt_test_support PUBLIC absl::status absl::statusor absl::strings
                      PRIVATE CURL::libcurl)
target_compile_definitions(hivt_test_support PRIVATE
                           HIVT_SERVER_BINARY="$<TARGET_FILE:hivt-server>")
add_dependencies(hivt_test_support hivt-server)
hivt_set_warnings(hivt_test_support)
