# Request building, pictures and channels, shared by hivt-client and the integration tests.
add_library(hivt_client_support STATIC channel.cc eval_report.cc scene_request.cc svg_writer.cc)
add_library(hivt::client_support ALIAS hivt_client_support)
target_include_directories(hivt_client_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                           ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(hivt_client_support PUBLIC hivt::proto hivt::scene hivt::map hivt::common
                      hivt::transport gRPC::grpc++ CLI11::CLI11 PRIVATE absl::str_format)
hivt_set_warnings(hivt_client_support)

# bench reads the server's /metrics over HTTP.
find_package(CURL REQUIRED)
add_executable(hivt-client main.cc bench.cc)
target_link_libraries(hivt-client PRIVATE hivt::client_support hivt::proto hivt::scene hivt::map
                      gRPC::grpc++ CLI11::CLI11 nlohmann_json::nlohmann_json absl::str_format
                      CURL::libcurl)
target_compile_definitions(hivt-client PRIVATE HIVT_VERSION="${PROJECT_VERSION}")
hivt_set_warnings(hivt-client)
