hivt_add_test(hivt_integration_test
  SOURCES batching_test.cc fault_test.cc hivt_server_test.cc lanelet2_server_test.cc
          osm_server_test.cc server_test.cc tls_test.cc
  DEPS hivt::test_support hivt::client_support hivt::reflection_proto hivt::proto hivt::scene
       hivt::map_tool
       gRPC::grpc++ absl::synchronization
  LABEL integration)
