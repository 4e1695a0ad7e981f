// ToGrpcStatus: the one place where an absl::Status becomes a grpc::Status.
#pragma once

#include <absl/status/status.h>
#include <grpcpp/support/status.h>

namespace hivt::service {

// Codes map one to one (absl and gRPC share the numbering); INTERNAL is logged at error.
grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace hivt::service
