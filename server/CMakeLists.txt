# hivt::server_lib: the server's configuration (ServerConfig and its key table) and its object
# graph (HivtServer), for hivt-server and its tests. Headers are included as "server/...".
hivt_add_library(server_lib
  SOURCES server.cc server_config.cc
  PUBLIC_DEPS hivt::serving hivt::serving_hivt hivt::service hivt::transport hivt::map
              hivt::scene hivt::common
  PRIVATE_DEPS gRPC::grpc++ gRPC::grpc++_reflection prometheus-cpp::pull spdlog::spdlog
               yaml-cpp absl::str_format)
target_include_directories(hivt_server_lib PUBLIC ${PROJECT_SOURCE_DIR})

add_executable(hivt-server main.cc thread_stack.cc)
target_link_libraries(hivt-server PRIVATE hivt::server_lib hivt::model spdlog::spdlog
                      CLI11::CLI11 ${CMAKE_DL_LIBS})
target_compile_definitions(hivt-server PRIVATE HIVT_VERSION="${PROJECT_VERSION}")
hivt_set_warnings(hivt-server)
