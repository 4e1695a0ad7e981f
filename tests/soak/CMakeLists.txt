# Long-running: HIVT_SOAK_SECONDS (default 600) of load; started first so it runs beside the rest.
hivt_add_test(hivt_soak_test
  SOURCES soak_test.cc
  DEPS hivt::test_support hivt::client_support hivt::proto hivt::scene gRPC::grpc++
       absl::synchronization
  LABEL soak
  TIMEOUT 900
  COST 100000)
