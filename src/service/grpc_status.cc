#include "service/grpc_status.h"

#include <spdlog/spdlog.h>

namespace hivt::service {

std::string CapMessage(absl::string_view message, size_t max_bytes) {
  if (message.size() <= max_bytes) return std::string(message);
  size_t end = max_bytes;
  // Back off over continuation bytes (10xxxxxx) so that no character is split.
  while (end > 0 && (static_cast<unsigned char>(message[end]) & 0xC0) == 0x80) --end;
  std::string capped(message.substr(0, end));
  capped += "\xE2\x80\xA6";  // U+2026 HORIZONTAL ELLIPSIS
  return capped;
}

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  if (status.code() == absl::StatusCode::kInternal) {
    spdlog::error("internal_error status={}", CapMessage(status.ToString()));
  }
  std::string message = CapMessage(status.message());
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::move(message));
}

}  // namespace hivt::service
