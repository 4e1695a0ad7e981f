# hivt::serving: predictors, the request executor, metrics and the server config. Headers are
# free of libtorch and gRPC.
hivt_add_library(serving
  SOURCES constant_velocity_predictor.cc metrics.cc predictor.cc request_executor.cc
          server_config.cc
  PUBLIC_DEPS hivt::scene hivt::common absl::synchronization absl::time Threads::Threads
  PRIVATE_DEPS prometheus-cpp::core absl::str_format)
