add_executable(hivt-server main.cc thread_stack.cc)
target_link_libraries(hivt-server PRIVATE hivt::service hivt::transport hivt::serving hivt::serving_hivt hivt::map
                      gRPC::grpc++ gRPC::grpc++_reflection prometheus-cpp::pull spdlog::spdlog
                      CLI11::CLI11 absl::synchronization ${CMAKE_DL_LIBS})
target_compile_definitions(hivt-server PRIVATE HIVT_VERSION="${PROJECT_VERSION}")
hivt_set_warnings(hivt-server)
