# hivt_synth_cli_test: the hivt-synth-traffic binary (tools/synth) end to end.
hivt_add_test(hivt_synth_cli_test
  SOURCES synth_cli_test.cc
  DEPS hivt::inspect hivt::scene hivt::common)
add_dependencies(hivt_synth_cli_test hivt-synth-traffic)
target_compile_definitions(hivt_synth_cli_test PRIVATE
                           HIVT_SYNTH_BINARY="$<TARGET_FILE:hivt-synth-traffic>")
