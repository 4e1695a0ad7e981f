# hivt_client_test: the client's evaluation report (per group, class, k and horizon) and chart.
hivt_add_test(hivt_client_test
  SOURCES eval_report_test.cc
  DEPS hivt::client_support hivt::scene)

# hivt_client_cli_test: the hivt-client binary's usage errors.
hivt_add_test(hivt_client_cli_test
  SOURCES client_cli_test.cc
  DEPS hivt::common)
add_dependencies(hivt_client_cli_test hivt-client)
target_compile_definitions(hivt_client_cli_test PRIVATE
                           HIVT_CLIENT_BINARY="$<TARGET_FILE:hivt-client>")
