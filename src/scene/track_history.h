// TrackHistories: a planner session's tracks (docs/api.md 5.2). The planner's tracker sends frames
// of tracked objects at its own timestamps; each track keeps its observations, and at every
// forecast frame they are resampled onto the model's 10 Hz grid of kHistorySteps steps ending at
// the frame's timestamp.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include "scene/scene_input.h"

namespace hivt::scene {

// One object of a tracker's frame.
struct TrackedObject {
  std::string track_id;
  ObjectType object_type = ObjectType::kUnknown;
  std::optional<AgentRole> role;  // nullopt: the track keeps its role (kOther when new)
  double x_m = 0.0;               // the session's core frame (metres)
  double y_m = 0.0;
  std::optional<double> heading_rad;
  std::optional<double> velocity_x_mps;
  std::optional<double> velocity_y_mps;
};

struct TrackedFrame {
  int64_t timestamp_ns = 0;  // the tracker's clock; strictly increasing within a session
  std::vector<TrackedObject> objects;
};

struct TrackHistoryOptions {
  int64_t max_interpolation_gap_ns = 300'000'000;  // sessions.max_interpolation_gap_ms
  int64_t track_timeout_ns = 1'000'000'000;        // sessions.track_timeout_ms
  double max_speed_mps = 100.0;                    // sessions.max_speed_mps
  int max_tracks = 256;                            // sessions.max_tracks (live tracks)
  int max_objects_per_frame = 256;                 // limits.max_agents_per_scene
  int max_track_id_bytes = 64;                     // limits.max_track_id_bytes
  // INVALID_ARGUMENT naming the option (by its config name) for a value that cannot work.
  absl::Status Validate() const;
};

// How far a tracker's position may stray beyond max_speed_mps × dt before a move counts as a jump:
// detection noise, which dominates the speed term between frames a few milliseconds apart.
inline constexpr double kJumpPositionNoiseM = 1.0;

struct FrameApplied {
  // Histories restarted at this frame, in frame order: the track moved farther than
  // max_speed_mps allows since its last observation (a tracker reusing an id for a new object).
  std::vector<std::string> restarted_track_ids;
  // Tracks ended at this frame, in the order they were first seen: not observed for more than
  // track_timeout_ns. A track observed in the frame never ends, however long it was away.
  std::vector<std::string> ended_track_ids;
};

// Not thread-safe: one per session, used under the session's lock.
class TrackHistories {
 public:
  // `options` must pass Validate().
  explicit TrackHistories(const TrackHistoryOptions& options);

  // Validates the whole frame first; on any error nothing of it is applied (state unchanged):
  // INVALID_ARGUMENT (invalid_frame) naming the field ("frame.objects[3].x: not finite"), or
  // RESOURCE_EXHAUSTED (session_limit) when the frame would leave more than max_tracks live.
  absl::StatusOr<FrameApplied> Apply(const TrackedFrame& frame);

  // One AgentInput per live track, resampled onto the 10 Hz grid ending at the last applied
  // frame's timestamp: history.size() == kHistorySteps, history[kNowStep] is "now". A grid time
  // is valid when observations a <= t <= b at most max_interpolation_gap_ns apart bracket it (an
  // exact hit counts); positions and velocities are interpolated linearly, headings on the
  // shortest arc, and a value only one of a and b has is taken from it. A track absent from the
  // last frame is therefore not valid now. Order: the order tracks were first seen (stable across
  // frames). Empty before the first frame.
  std::vector<AgentInput> Agents() const;

  bool empty() const { return tracks_.empty(); }
  int live_tracks() const { return static_cast<int>(tracks_.size()); }
  // The last applied frame's timestamp; 0 before the first frame.
  int64_t last_timestamp_ns() const { return last_timestamp_ns_; }
  // Memory held, for the session byte bound (sessions.max_session_mb).
  int64_t ApproximateBytes() const;

 private:
  struct Observation {
    int64_t timestamp_ns = 0;
    double x_m = 0.0;
    double y_m = 0.0;
    std::optional<double> heading_rad;
    std::optional<double> velocity_x_mps;
    std::optional<double> velocity_y_mps;
  };
  struct Track {
    std::string track_id;
    ObjectType object_type = ObjectType::kUnknown;  // the newest observation's
    AgentRole role = AgentRole::kOther;
    std::vector<Observation> observations;  // oldest first; never empty
  };

  absl::Status ValidateFrame(const TrackedFrame& frame) const;
  bool TimedOut(const Track& track, int64_t timestamp_ns) const;
  bool IsJump(const Track& track, const Observation& next) const;
  void RemoveTracks(const std::vector<bool>& remove, std::vector<std::string>& removed_ids);
  void ClearRole(AgentRole role);
  void Prune(Track& track) const;
  AgentState Resample(const Track& track, uint64_t grid_age_ns) const;  // ns before "now"

  TrackHistoryOptions options_;
  bool has_frame_ = false;
  int64_t last_timestamp_ns_ = 0;
  std::vector<Track> tracks_;                               // in the order first seen
  std::unordered_map<std::string, size_t> index_by_track_;  // into tracks_
};

}  // namespace hivt::scene
