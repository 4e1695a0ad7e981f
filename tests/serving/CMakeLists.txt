hivt_add_test(hivt_serving_test
  SOURCES batch_policy_test.cc constant_velocity_predictor_test.cc dynamic_batcher_test.cc
          map_resolver_test.cc
  DEPS hivt::serving hivt::scene)

# HiVT behind the Predictor interface (libtorch; kept apart from the torch-free tests above so
# those also run under TSan).
hivt_add_test(hivt_serving_model_test
  SOURCES hivt_predictor_test.cc
  DEPS hivt::serving_hivt hivt::map hivt::geo hivt::scene)
