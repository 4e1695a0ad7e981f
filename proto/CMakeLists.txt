# hivt::proto: the wire contract (hivt.v1) plus the standard health protocol for clients.
hivt_add_proto_library(proto
  ROOT ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOS hivt/v1/scene.proto hivt/v1/forecast.proto hivt/v1/session.proto
         hivt/v1/prediction_service.proto
         grpc/health/v1/health.proto)
