// The `sessions` section of the server config (planner sessions, service/session_service.h);
// apart from the service so that the config needs no gRPC headers.
#pragma once

#include <absl/status/status.h>
#include <absl/time/time.h>

namespace hivt::service {

// The longest per-frame deadline an open may ask for.
inline constexpr int kMaxSessionFrameDeadlineMs = 10'000;

struct SessionOptions {
  int max_sessions = 64;        // open sessions; more: RESOURCE_EXHAUSTED at open
  int max_tracks = 256;         // live tracks per session; more: that frame is refused
  int max_replay_frames = 100;  // SessionOpen.replay_frames
  int max_session_mb = 64;      // a session's pinned map, histories and modes
  absl::Duration frame_deadline = absl::Milliseconds(100);  // when an open states none
  absl::Duration idle_timeout = absl::Seconds(30);          // no frame for this long: UNAVAILABLE
  absl::Duration track_timeout = absl::Milliseconds(1000);  // a track not seen this long ends
  absl::Duration max_interpolation_gap = absl::Milliseconds(300);  // longer gaps stay invalid
  double max_speed_mps = 100.0;         // faster since the last observation: the track restarts
  double mode_match_threshold_m = 2.0;  // mean distance within which a mode keeps its id
  absl::Status Validate() const;
};

}  // namespace hivt::service
