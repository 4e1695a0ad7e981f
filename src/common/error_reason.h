// ErrorReason: the stable snake_case catalog of why a request failed. A reason rides on an
// absl::Status as a payload; it prefixes the message and labels the failure metric.
#pragma once

#include <cstddef>
#include <string>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>

namespace hivt {

enum class ErrorReason {
  kUnknown,
  kInvalidRequest,    // the request as a whole (no scenes, too many scenes)
  kInvalidScene,      // a scene field (city, frame, horizon, modes)
  kInvalidAgent,      // an agent field (track id, type, role)
  kInvalidHistory,    // a history state (count, non-finite values, no valid step)
  kInvalidMap,        // an inline map that does not parse
  kMapUnavailable,    // the requested map is not known to the server
  kUnimplemented,     // a valid request for something this build does not do yet
  kQueueFull,         // backpressure
  kDeadlineExceeded,  // expired before the model ran
  kShuttingDown,      // draining
  kInternal,          // our bug
  kInvalidFrame,      // a session frame (time going backwards, a bad tracked object)
  kSessionLimit,      // a session bound (sessions, tracks, bytes)
  kSessionIdle,       // a session that sent no frame for its idle timeout
};
inline constexpr int kNumErrorReasons = 15;

// The stable name, e.g. "invalid_history".
absl::string_view ErrorReasonName(ErrorReason reason);

// Builds a status of `code` whose message is "<reason>: <message>" and whose payload is the reason.
absl::Status MakeError(absl::StatusCode code, ErrorReason reason, absl::string_view message);

// Shorthand for the most common case: INVALID_ARGUMENT naming a field.
absl::Status InvalidArgument(ErrorReason reason, absl::string_view field, absl::string_view what);

// `status` with `parent` (e.g. "scenes[3]") before the field path its message starts with, after
// the reason prefix: "invalid_map: hd_map.lanes[2]: x" becomes
// "invalid_map: scenes[3].hd_map.lanes[2]: x"; a message that names no field gets "scenes[3]: ".
// Code and payloads are kept; OK stays OK.
absl::Status WithParentField(const absl::Status& status, absl::string_view parent);

// The most bytes of message text a status carries to the caller. Messages may quote the
// caller's input (a bad JSON token, an id); an unbounded one would exceed the client's metadata
// limit and arrive as RESOURCE_EXHAUSTED instead of the real status.
inline constexpr size_t kMaxStatusMessageBytes = 512;

// `message` cut to at most `max_bytes` bytes on a UTF-8 character boundary, then "…" when
// anything was cut. The start (the reason prefix and the field path) is always kept.
std::string CapMessage(absl::string_view message, size_t max_bytes = kMaxStatusMessageBytes);

// The reason attached by MakeError, or kUnknown for OK / foreign statuses.
ErrorReason ReasonOf(const absl::Status& status);

// The status message without the "<reason>: " prefix MakeError gave it (for a message that is
// wrapped into another error of the same or another reason).
absl::string_view StatusDetail(const absl::Status& status);

}  // namespace hivt
