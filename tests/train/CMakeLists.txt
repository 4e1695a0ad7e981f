# hivt_train_cli_test: the hivt-train binary (tools/train) end to end.
hivt_add_test(hivt_train_cli_test
  SOURCES train_cli_test.cc
  DEPS hivt::common)
add_dependencies(hivt_train_cli_test hivt-train)
target_compile_definitions(hivt_train_cli_test PRIVATE HIVT_TRAIN_BINARY="$<TARGET_FILE:hivt-train>")
