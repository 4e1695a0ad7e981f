hivt_add_test(hivt_common_test
  SOURCES config_reader_test.cc csv_test.cc error_reason_test.cc
  DEPS hivt::common)
