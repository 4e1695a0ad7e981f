#include "service/grpc_status.h"

#include <spdlog/spdlog.h>

namespace hivt::service {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  if (status.code() == absl::StatusCode::kInternal) {
    spdlog::error("internal_error status={}", CapMessage(status.ToString()));
  }
  std::string message = CapMessage(status.message());
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::move(message));
}

}  // namespace hivt::service
