add_executable(hivt-client main.cc scene_request.cc svg_writer.cc)
target_link_libraries(hivt-client PRIVATE hivt::proto hivt::scene gRPC::grpc++ CLI11::CLI11
                      nlohmann_json::nlohmann_json absl::str_format)
target_include_directories(hivt-client PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(hivt-client PRIVATE HIVT_VERSION="${PROJECT_VERSION}")
hivt_set_warnings(hivt-client)
