// ToGrpcStatus: the one place where an absl::Status becomes a grpc::Status.
#pragma once

#include <cstddef>
#include <string>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>
#include <grpcpp/support/status.h>

namespace hivt::service {

// The most bytes of message text a status carries to the caller. Messages may quote the
// caller's input (a bad JSON token, an id); an unbounded one would exceed the client's metadata
// limit and arrive as RESOURCE_EXHAUSTED instead of the real status.
inline constexpr size_t kMaxStatusMessageBytes = 512;

// `message` cut to at most `max_bytes` bytes on a UTF-8 character boundary, then "…" when
// anything was cut. The start (the reason prefix and the field path) is always kept.
std::string CapMessage(absl::string_view message, size_t max_bytes = kMaxStatusMessageBytes);

// Codes map one to one (absl and gRPC share the numbering); the message is capped by
// CapMessage; INTERNAL is logged at error.
grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace hivt::service
