# hivt::service: gRPC callback services over the core; generated types end here.
hivt_add_library(service
  SOURCES grpc_status.cc predict_admission.cc proto_convert.cc services.cc session_options.cc
          session_service.cc
          frames.cc
  PUBLIC_DEPS hivt::proto hivt::serving hivt::map hivt::scene hivt::geo gRPC::grpc++
  PRIVATE_DEPS spdlog::spdlog absl::str_format)

# hivt::transport: TLS / mTLS credentials for the server and its clients (no generated types, so
# hivt-client links it without the service core).
hivt_add_library(transport
  SOURCES transport_security.cc
  PUBLIC_DEPS gRPC::grpc++)
