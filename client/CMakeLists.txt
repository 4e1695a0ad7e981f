# Request building, pictures, channels, measurement and session replay, shared by hivt-client and
# the tests.
hivt_add_library(client_support
  SOURCES channel.cc eval_report.cc measurement.cc replay.cc scene_request.cc svg_writer.cc
  PUBLIC_DEPS hivt::proto hivt::scene hivt::map hivt::common hivt::transport gRPC::grpc++
              CLI11::CLI11 nlohmann_json::nlohmann_json
  PRIVATE_DEPS absl::str_format)
# Its headers are included without a folder ("scene_request.h").
target_include_directories(hivt_client_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# bench reads the server's /metrics over HTTP (libcurl).
add_executable(hivt-client main.cc bench.cc)
target_link_libraries(hivt-client PRIVATE hivt::client_support hivt::proto hivt::scene hivt::map
                      gRPC::grpc++ CLI11::CLI11 nlohmann_json::nlohmann_json absl::str_format
                      CURL::libcurl)
target_compile_definitions(hivt-client PRIVATE HIVT_VERSION="${PROJECT_VERSION}")
hivt_set_warnings(hivt-client)

# The Python client (hivt_client) and its generated hivt.v1 stubs.
add_subdirectory(python)
