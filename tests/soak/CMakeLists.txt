# Long-running: ctest -L soak (scripts/test.sh runs it with HIVT_SOAK_SECONDS).
hivt_add_test(hivt_soak_test
  SOURCES soak_test.cc
  DEPS hivt::test_support hivt::client_support hivt::proto hivt::scene gRPC::grpc++
       absl::synchronization
  LABEL soak
  TIMEOUT 900)
