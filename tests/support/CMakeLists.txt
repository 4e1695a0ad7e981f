# Test doubles and helpers shared by the test binaries.
hivt_add_proto_library(reflection_proto
  ROOT ${CMAKE_CURRENT_SOURCE_DIR}/proto
  PROTOS grpc/reflection/v1alpha/reflection.proto)

add_library(hivt_test_support STATIC server_process.cc)
add_library(hivt::test_support ALIAS hivt_test_support)
target_include_directories(hivt_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(hivt_test_support PUBLIC absl::status absl::statusor absl::strings
                      absl::time GTest::gtest PRIVATE CURL::libcurl)
target_compile_definitions(hivt_test_support PRIVATE
                           HIVT_SERVER_BINARY="$<TARGET_FILE:hivt-server>")
add_dependencies(hivt_test_support hivt-server)
hivt_set_warnings(hivt_test_support)

# The main of every test binary: tests/CMakeLists.txt links it in place of gtest_main. Under
# CI=true a skipped test fails its binary (ci_skips.h). With it every binary finds the reference
# fixtures, shared or bundled (fixture_paths.h), which CI requires to be the shared ones.
add_library(hivt_test_main OBJECT test_main.cc ci_skips.cc fixture_paths.cc)
add_library(hivt::test_main ALIAS hivt_test_main)
target_include_directories(hivt_test_main PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(hivt_test_main PUBLIC GTest::gmock GTest::gtest hivt::common)
hivt_set_warnings(hivt_test_main)

hivt_add_test(hivt_support_test
  SOURCES ci_skips_test.cc fixture_paths_test.cc forecast_checks_test.cc
  DEPS hivt::proto nlohmann_json::nlohmann_json
  LABEL unit)

# The CI rule end to end, on a binary that skips: it must fail under CI=true and pass without.
add_executable(ci_skip_probe ci_skip_probe.cc)
target_link_libraries(ci_skip_probe PRIVATE hivt::test_main)
hivt_set_warnings(ci_skip_probe)
add_test(NAME support_ci_skip_fails_under_ci
         COMMAND ${CMAKE_COMMAND} -DPROBE=$<TARGET_FILE:ci_skip_probe>
                 -DLOG=${CMAKE_CURRENT_BINARY_DIR}/ci_skip_probe.log
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/ci_skip_check.cmake)
set_tests_properties(support_ci_skip_fails_under_ci PROPERTIES LABELS unit TIMEOUT 120)
