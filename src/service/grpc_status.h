// ToGrpcStatus: the one place where an absl::Status becomes a grpc::Status.
#pragma once

#include <cstddef>
#include <string>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>
#include <grpcpp/support/status.h>

#include "common/error_reason.h"

namespace hivt::service {

// The cap of every message sent (common/error_reason.h), under the names this layer had.
using ::hivt::CapMessage;
using ::hivt::kMaxStatusMessageBytes;

// Codes map one to one (absl and gRPC share the numbering); the message is capped by
// CapMessage; INTERNAL is logged at error.
grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace hivt::service
