#include "service/session_options.h"

#include <absl/strings/str_cat.h>

namespace hivt::service {

absl::Status SessionOptions::Validate() const {
  auto positive = [](bool ok, absl::string_view key) {
    return ok ? absl::OkStatus()
              : absl::InvalidArgumentError(absl::StrCat("sessions.", key, ": must be positive"));
  };
  absl::Status status = positive(max_sessions > 0, "max_sessions");
  if (status.ok()) status = positive(max_tracks > 0, "max_tracks");
  if (status.ok()) status = positive(max_replay_frames >= 0, "max_replay_frames");
  if (status.ok()) status = positive(max_session_mb > 0, "max_session_mb");
  if (status.ok()) status = positive(frame_deadline > absl::ZeroDuration(), "frame_deadline_ms");
  if (status.ok()) status = positive(idle_timeout > absl::ZeroDuration(), "idle_timeout_s");
  if (status.ok()) status = positive(track_timeout > absl::ZeroDuration(), "track_timeout_ms");
  if (status.ok()) {
    status = positive(max_interpolation_gap > absl::ZeroDuration(), "max_interpolation_gap_ms");
  }
  if (status.ok()) status = positive(max_speed_mps > 0.0, "max_speed_mps");
  if (status.ok()) status = positive(mode_match_threshold_m > 0.0, "mode_match_threshold_m");
  if (status.ok() && frame_deadline > absl::Milliseconds(kMaxSessionFrameDeadlineMs)) {
    status = absl::InvalidArgumentError(
        absl::StrCat("sessions.frame_deadline_ms: at most ", kMaxSessionFrameDeadlineMs));
  }
  return status;
}

}  // namespace hivt::service
