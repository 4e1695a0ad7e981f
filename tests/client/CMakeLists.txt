# hivt_client_test: the client's evaluation report (per group, class, k and horizon) and chart.
hivt_add_test(hivt_client_test
  SOURCES eval_report_test.cc
  DEPS hivt::client_support hivt::scene)
