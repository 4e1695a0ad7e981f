#include "service/grpc_status.h"

#include <spdlog/spdlog.h>

namespace hivt::service {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  if (status.code() == absl::StatusCode::kInternal) {
    spdlog::error("internal_error status={}", status.ToString());
  }
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

}  // namespace hivt::service
