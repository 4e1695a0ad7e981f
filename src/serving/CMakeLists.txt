# hivt::serving: predictors, the dynamic batcher and its policy and schedulers, the map resolver
# and metrics. Headers are free of libtorch and gRPC.
hivt_add_library(serving
  SOURCES batch_policy.cc constant_velocity_predictor.cc dynamic_batcher.cc map_resolver.cc
          metrics.cc predictor.cc scheduler.cc
  PUBLIC_DEPS hivt::scene hivt::map hivt::common absl::synchronization absl::time Threads::Threads
  PRIVATE_DEPS prometheus-cpp::core absl::str_format spdlog::spdlog)

# hivt::serving_hivt: HiVT behind the Predictor interface (links libtorch through hivt::model;
# kept apart so that the batcher and its tests stay torch-free).
hivt_add_library(serving_hivt
  SOURCES hivt_predictor.cc
  PUBLIC_DEPS hivt::serving hivt::model hivt::common
  PRIVATE_DEPS hivt::features hivt::map)
