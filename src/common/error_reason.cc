#include "common/error_reason.h"

#include <absl/strings/ascii.h>
#include <absl/strings/cord.h>
#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/strip.h>

namespace hivt {
namespace {

constexpr absl::string_view kPayloadUrl = "type.hivt/error_reason";

constexpr ErrorReason kAllReasons[] = {
    ErrorReason::kUnknown,          ErrorReason::kInvalidRequest, ErrorReason::kInvalidScene,
    ErrorReason::kInvalidAgent,     ErrorReason::kInvalidHistory, ErrorReason::kInvalidMap,
    ErrorReason::kMapUnavailable,   ErrorReason::kUnimplemented,  ErrorReason::kQueueFull,
    ErrorReason::kDeadlineExceeded, ErrorReason::kShuttingDown,   ErrorReason::kInternal,
    ErrorReason::kInvalidFrame,     ErrorReason::kSessionLimit,   ErrorReason::kSessionIdle,
};
static_assert(sizeof(kAllReasons) / sizeof(kAllReasons[0]) == kNumErrorReasons);

}  // namespace

absl::string_view ErrorReasonName(ErrorReason reason) {
  switch (reason) {
    case ErrorReason::kUnknown:
      return "unknown";
    case ErrorReason::kInvalidRequest:
      return "invalid_request";
    case ErrorReason::kInvalidScene:
      return "invalid_scene";
    case ErrorReason::kInvalidAgent:
      return "invalid_agent";
    case ErrorReason::kInvalidHistory:
      return "invalid_history";
    case ErrorReason::kInvalidMap:
      return "invalid_map";
    case ErrorReason::kMapUnavailable:
      return "map_unavailable";
    case ErrorReason::kUnimplemented:
      return "unimplemented";
    case ErrorReason::kQueueFull:
      return "queue_full";
    case ErrorReason::kDeadlineExceeded:
      return "deadline_exceeded";
    case ErrorReason::kShuttingDown:
      return "shutting_down";
    case ErrorReason::kInternal:
      return "internal";
    case ErrorReason::kInvalidFrame:
      return "invalid_frame";
    case ErrorReason::kSessionLimit:
      return "session_limit";
    case ErrorReason::kSessionIdle:
      return "session_idle";
  }
  return "unknown";
}

absl::Status MakeError(absl::StatusCode code, ErrorReason reason, absl::string_view message) {
  absl::Status status(code, absl::StrCat(ErrorReasonName(reason), ": ", message));
  status.SetPayload(kPayloadUrl, absl::Cord(ErrorReasonName(reason)));
  return status;
}

absl::Status InvalidArgument(ErrorReason reason, absl::string_view field, absl::string_view what) {
  return MakeError(absl::StatusCode::kInvalidArgument, reason, absl::StrCat(field, ": ", what));
}

absl::Status WithParentField(const absl::Status& status, absl::string_view parent) {
  if (status.ok()) return status;
  absl::string_view message = status.message();
  absl::string_view prefix;
  const ErrorReason reason = ReasonOf(status);
  const std::string reason_prefix = absl::StrCat(ErrorReasonName(reason), ": ");
  if (reason != ErrorReason::kUnknown && absl::StartsWith(message, reason_prefix)) {
    prefix = message.substr(0, reason_prefix.size());
    message.remove_prefix(reason_prefix.size());
  }
  // A field path: an identifier followed by '.', '[' or ':'.
  size_t length = 0;
  while (length < message.size() &&
         (absl::ascii_islower(message[length]) || absl::ascii_isdigit(message[length]) ||
          message[length] == '_')) {
    ++length;
  }
  const bool names_field =
      length > 0 && length < message.size() &&
      (message[length] == '.' || message[length] == '[' || message[length] == ':');
  absl::Status prefixed(status.code(),
                        absl::StrCat(prefix, parent, names_field ? "." : ": ", message));
  status.ForEachPayload([&prefixed](absl::string_view url, const absl::Cord& payload) {
    prefixed.SetPayload(url, payload);
  });
  return prefixed;
}

std::string CapMessage(absl::string_view message, size_t max_bytes) {
  if (message.size() <= max_bytes) return std::string(message);
  size_t end = max_bytes;
  // Back off over continuation bytes (10xxxxxx) so that no character is split.
  while (end > 0 && (static_cast<unsigned char>(message[end]) & 0xC0) == 0x80) --end;
  std::string capped(message.substr(0, end));
  capped += "\xE2\x80\xA6";  // U+2026 HORIZONTAL ELLIPSIS
  return capped;
}

ErrorReason ReasonOf(const absl::Status& status) {
  absl::optional<absl::Cord> payload = status.GetPayload(kPayloadUrl);
  if (!payload.has_value()) return ErrorReason::kUnknown;
  for (ErrorReason reason : kAllReasons) {
    if (*payload == ErrorReasonName(reason)) return reason;
  }
  return ErrorReason::kUnknown;
}

absl::string_view StatusDetail(const absl::Status& status) {
  return absl::StripPrefix(status.message(), absl::StrCat(ErrorReasonName(ReasonOf(status)), ": "));
}

}  // namespace hivt
