# The server's configuration (its key table, the deprecated keys, deploy/server.yaml) and its
# object graph (HivtServer). Links libtorch through the HiVT predictor, so the exposer's threads
# need the server's stack correction (server/thread_stack.cc) here too.
hivt_add_test(hivt_server_test
  SOURCES server_config_test.cc server_test.cc ${PROJECT_SOURCE_DIR}/server/thread_stack.cc
  DEPS hivt::server_lib hivt::common ${CMAKE_DL_LIBS})
