hivt_add_test(hivt_serving_test
  SOURCES constant_velocity_predictor_test.cc request_executor_test.cc server_config_test.cc
  DEPS hivt::serving hivt::scene)
