# hivt_inspect_test: hivt-inspect against every fixtures/preprocess and fixtures/osm scene (through
# the tool's library), compare's tolerances and exemptions, and the binary's exit codes and errors
# (the lanelet2 subcommand on a scene map converted by hivt::map_tool).
hivt_add_test(hivt_inspect_test
  SOURCES inspect_test_support.cc fixture_parity_test.cc compare_test.cc cli_test.cc
  DEPS hivt::inspect hivt::map_tool hivt::common nlohmann_json::nlohmann_json
  LABEL unit)
add_dependencies(hivt_inspect_test hivt-inspect)
target_compile_definitions(hivt_inspect_test PRIVATE
  HIVT_INSPECT_BINARY="$<TARGET_FILE:hivt-inspect>")
