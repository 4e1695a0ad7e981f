# hivt_client_test: the client's evaluation report (per group, class, k and horizon) and chart,
# the load generators' percentiles and window, and replay's frame builder and report.
hivt_add_test(hivt_client_test
  SOURCES eval_report_test.cc measurement_test.cc replay_test.cc
  DEPS hivt::client_support hivt::scene)

# hivt_client_cli_test: the hivt-client binary's usage errors, and predict with a Lanelet2 map
# (converted by hivt-map) against the real hivt-server.
hivt_add_test(hivt_client_cli_test
  SOURCES client_cli_test.cc
  DEPS hivt::test_support hivt::common nlohmann_json::nlohmann_json
  LABEL integration)
add_dependencies(hivt_client_cli_test hivt-client hivt-map)
target_compile_definitions(hivt_client_cli_test PRIVATE
                           HIVT_CLIENT_BINARY="$<TARGET_FILE:hivt-client>"
                           HIVT_MAP_BINARY="$<TARGET_FILE:hivt-map>")

# hivt_client_replay_test: hivt-client replay against the real hivt-server (deploy/server.yaml).
hivt_add_test(hivt_client_replay_test
  SOURCES replay_cli_test.cc
  DEPS hivt::test_support hivt::common nlohmann_json::nlohmann_json
  LABEL integration)
add_dependencies(hivt_client_replay_test hivt-client)
target_compile_definitions(hivt_client_replay_test PRIVATE
                           HIVT_CLIENT_BINARY="$<TARGET_FILE:hivt-client>")

# The Python client (client/python), with Debian's python3 and the generated stubs on PYTHONPATH:
# python_session against scripted in-process servers, python_client against real hivt-server
# processes.
find_program(HIVT_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
get_target_property(hivt_python_path hivt_python_stubs HIVT_PYTHONPATH)
add_test(NAME python_session
         COMMAND ${HIVT_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python_session_test.py)
set_tests_properties(python_session PROPERTIES LABELS unit TIMEOUT 120
                     ENVIRONMENT PYTHONPATH=${hivt_python_path})
add_test(NAME python_client
         COMMAND ${HIVT_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py
                 --server $<TARGET_FILE:hivt-server> --source-dir ${PROJECT_SOURCE_DIR})
set_tests_properties(python_client PROPERTIES LABELS integration TIMEOUT 300
                     ENVIRONMENT PYTHONPATH=${hivt_python_path})
