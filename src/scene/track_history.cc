#include "scene/track_history.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <string_view>
#include <unordered_set>
#include <utility>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "scene/frame.h"
#include "scene/rules.h"

namespace hivt::scene {
namespace {

constexpr int64_t kGridStepNs = 100'000'000;  // the model's 10 Hz
constexpr double kNsPerSecond = 1e9;

// `later` - `earlier` for later >= earlier, exact over the whole int64 range (a signed difference
// overflows for timestamps more than 292 years apart).
uint64_t NsBetween(int64_t earlier, int64_t later) {
  return static_cast<uint64_t>(later) - static_cast<uint64_t>(earlier);
}

double Lerp(double a, double b, double weight) { return a + weight * (b - a); }

// On the shortest arc, in [-pi, pi).
double LerpAngle(double a, double b, double weight) {
  return WrapAngle(a + weight * WrapAngle(b - a));
}

// Both values interpolated when both are present, else the one that is.
template <typename Interpolate>
std::optional<double> InterpolateOptional(const std::optional<double>& a,
                                          const std::optional<double>& b, Interpolate interpolate) {
  if (a && b) return interpolate(*a, *b);
  return a ? a : b;
}

absl::Status CheckFinite(const std::string& field, const char* name, double value) {
  if (std::isfinite(value)) return absl::OkStatus();
  return InvalidArgument(ErrorReason::kInvalidFrame, absl::StrCat(field, ".", name), "not finite");
}

absl::Status CheckPosition(const std::string& field, const char* name, double value) {
  HIVT_RETURN_IF_ERROR(CheckFinite(field, name, value));
  if (std::abs(value) <= kMaxCityCoordinateM) return absl::OkStatus();
  return InvalidArgument(ErrorReason::kInvalidFrame, absl::StrCat(field, ".", name),
                         absl::StrCat(value, " m is beyond the frame's bound of |", name,
                                      "| <= ", kMaxCityCoordinateM, " m"));
}

absl::Status CheckOptionalFinite(const std::string& field, const char* name,
                                 const std::optional<double>& value) {
  return value ? CheckFinite(field, name, *value) : absl::OkStatus();
}

// The object's own fields; `field` is its path ("frame.objects[3]").
absl::Status ValidateObject(const TrackedObject& object, const std::string& field,
                            const TrackHistoryOptions& options) {
  if (object.track_id.empty()) {
    return InvalidArgument(ErrorReason::kInvalidFrame, field + ".track_id", "empty");
  }
  if (static_cast<int>(object.track_id.size()) > options.max_track_id_bytes) {
    return InvalidArgument(ErrorReason::kInvalidFrame, field + ".track_id",
                           absl::StrCat("longer than ", options.max_track_id_bytes, " bytes"));
  }
  HIVT_RETURN_IF_ERROR(CheckPosition(field, "x", object.x_m));
  HIVT_RETURN_IF_ERROR(CheckPosition(field, "y", object.y_m));
  HIVT_RETURN_IF_ERROR(CheckOptionalFinite(field, "heading_rad", object.heading_rad));
  HIVT_RETURN_IF_ERROR(CheckOptionalFinite(field, "velocity_x_mps", object.velocity_x_mps));
  return CheckOptionalFinite(field, "velocity_y_mps", object.velocity_y_mps);
}

// FOCAL and AV name one track each.
bool IsSingularRole(AgentRole role) { return role == AgentRole::kFocal || role == AgentRole::kAv; }

}  // namespace

absl::Status TrackHistoryOptions::Validate() const {
  if (max_interpolation_gap_ns < 0) {
    return absl::InvalidArgumentError("sessions.max_interpolation_gap_ms: must not be negative");
  }
  if (track_timeout_ns <= 0) {
    return absl::InvalidArgumentError("sessions.track_timeout_ms: must be positive");
  }
  if (!(std::isfinite(max_speed_mps) && max_speed_mps > 0.0)) {
    return absl::InvalidArgumentError("sessions.max_speed_mps: must be a positive number");
  }
  if (max_tracks < 1) {
    return absl::InvalidArgumentError("sessions.max_tracks: must be at least 1");
  }
  if (max_objects_per_frame < 1) {
    return absl::InvalidArgumentError("limits.max_agents_per_scene: must be at least 1");
  }
  if (max_track_id_bytes < 1) {
    return absl::InvalidArgumentError("limits.max_track_id_bytes: must be at least 1");
  }
  return absl::OkStatus();
}

TrackHistories::TrackHistories(const TrackHistoryOptions& options) : options_(options) {}

absl::Status TrackHistories::ValidateFrame(const TrackedFrame& frame) const {
  if (has_frame_ && frame.timestamp_ns <= last_timestamp_ns_) {
    return InvalidArgument(ErrorReason::kInvalidFrame, "frame.timestamp_ns",
                           absl::StrCat(frame.timestamp_ns, " is not after the previous frame's ",
                                        last_timestamp_ns_));
  }
  if (static_cast<int>(frame.objects.size()) > options_.max_objects_per_frame) {
    return InvalidArgument(
        ErrorReason::kInvalidFrame, "frame.objects",
        absl::StrCat(frame.objects.size(), " objects exceed the limit of ",
                     options_.max_objects_per_frame, " (limits.max_agents_per_scene)"));
  }
  std::unordered_set<std::string_view> track_ids;
  std::unordered_set<AgentRole> singular_roles;
  for (size_t i = 0; i < frame.objects.size(); ++i) {
    const TrackedObject& object = frame.objects[i];
    const std::string field = absl::StrCat("frame.objects[", i, "]");
    HIVT_RETURN_IF_ERROR(ValidateObject(object, field, options_));
    if (!track_ids.insert(object.track_id).second) {
      return InvalidArgument(ErrorReason::kInvalidFrame, field + ".track_id",
                             absl::StrCat("duplicate track id '", object.track_id, "'"));
    }
    if (object.role && IsSingularRole(*object.role) &&
        !singular_roles.insert(*object.role).second) {
      return InvalidArgument(ErrorReason::kInvalidFrame, field + ".role",
                             *object.role == AgentRole::kFocal
                                 ? "a second focal object; at most one per frame"
                                 : "a second AV object; at most one per frame");
    }
  }
  return absl::OkStatus();
}

bool TrackHistories::TimedOut(const Track& track, int64_t timestamp_ns) const {
  return NsBetween(track.observations.back().timestamp_ns, timestamp_ns) >
         static_cast<uint64_t>(options_.track_timeout_ns);
}

bool TrackHistories::IsJump(const Track& track, const Observation& next) const {
  const Observation& last = track.observations.back();
  const double elapsed_s =
      static_cast<double>(NsBetween(last.timestamp_ns, next.timestamp_ns)) / kNsPerSecond;
  const double distance_m = std::hypot(next.x_m - last.x_m, next.y_m - last.y_m);
  return distance_m > options_.max_speed_mps * elapsed_s + kJumpPositionNoiseM;
}

void TrackHistories::RemoveTracks(const std::vector<bool>& remove,
                                  std::vector<std::string>& removed_ids) {
  std::vector<Track> kept;
  kept.reserve(tracks_.size());
  for (size_t i = 0; i < tracks_.size(); ++i) {
    if (remove[i]) {
      removed_ids.push_back(std::move(tracks_[i].track_id));
    } else {
      kept.push_back(std::move(tracks_[i]));
    }
  }
  tracks_ = std::move(kept);
  index_by_track_.clear();
  for (size_t i = 0; i < tracks_.size(); ++i) index_by_track_.emplace(tracks_[i].track_id, i);
}

void TrackHistories::ClearRole(AgentRole role) {
  for (Track& track : tracks_) {
    if (track.role == role) track.role = AgentRole::kOther;
  }
}

absl::StatusOr<FrameApplied> TrackHistories::Apply(const TrackedFrame& frame) {
  HIVT_RETURN_IF_ERROR(ValidateFrame(frame));

  std::vector<bool> observed(tracks_.size(), false);
  int new_tracks = 0;
  for (const TrackedObject& object : frame.objects) {
    if (auto it = index_by_track_.find(object.track_id); it != index_by_track_.end()) {
      observed[it->second] = true;
    } else {
      ++new_tracks;
    }
  }
  std::vector<bool> ends(tracks_.size(), false);
  int ending = 0;
  for (size_t i = 0; i < tracks_.size(); ++i) {
    ends[i] = !observed[i] && TimedOut(tracks_[i], frame.timestamp_ns);
    ending += ends[i] ? 1 : 0;
  }
  const int live_after = live_tracks() - ending + new_tracks;
  if (live_after > options_.max_tracks) {
    return MakeError(
        absl::StatusCode::kResourceExhausted, ErrorReason::kSessionLimit,
        absl::StrCat("frame.objects: ", live_after,
                     " live tracks would exceed sessions.max_tracks (", options_.max_tracks, ")"));
  }

  // Valid: from here on the frame is applied whole.
  FrameApplied applied;
  if (ending > 0) RemoveTracks(ends, applied.ended_track_ids);
  for (const TrackedObject& object : frame.objects) {
    const Observation observation{
        frame.timestamp_ns,    object.x_m,           object.y_m, object.heading_rad,
        object.velocity_x_mps, object.velocity_y_mps};
    const auto [it, is_new] = index_by_track_.try_emplace(object.track_id, tracks_.size());
    if (is_new) tracks_.emplace_back().track_id = object.track_id;
    Track& track = tracks_[it->second];
    if (!is_new && IsJump(track, observation)) {
      track.observations.clear();
      applied.restarted_track_ids.push_back(object.track_id);
    }
    track.observations.push_back(observation);
    track.object_type = object.object_type;
    if (object.role) {
      if (IsSingularRole(*object.role)) ClearRole(*object.role);
      track.role = *object.role;
    }
  }
  has_frame_ = true;
  last_timestamp_ns_ = frame.timestamp_ns;
  for (Track& track : tracks_) Prune(track);
  return applied;
}

void TrackHistories::Prune(Track& track) const {
  // The oldest grid time, less the longest gap it may be interpolated across: no later frame's
  // grid reaches an observation before that. The last observation stays for the jump and timeout
  // checks.
  const uint64_t kept_ns = static_cast<uint64_t>(kNowStep) * kGridStepNs +
                           static_cast<uint64_t>(options_.max_interpolation_gap_ns);
  std::vector<Observation>& observations = track.observations;
  const auto first_kept = std::partition_point(
      observations.begin(), std::prev(observations.end()), [&](const Observation& observation) {
        return NsBetween(observation.timestamp_ns, last_timestamp_ns_) > kept_ns;
      });
  observations.erase(observations.begin(), first_kept);
}

AgentState TrackHistories::Resample(const Track& track, uint64_t grid_age_ns) const {
  // Ages (nanoseconds before the last frame) rather than timestamps: never negative, and no grid
  // time can overflow int64.
  const auto age_ns = [&](const Observation& observation) {
    return NsBetween(observation.timestamp_ns, last_timestamp_ns_);
  };
  const std::vector<Observation>& observations = track.observations;
  const auto after = std::partition_point(
      observations.begin(), observations.end(),
      [&](const Observation& observation) { return age_ns(observation) > grid_age_ns; });
  if (after == observations.end()) return {};
  if (age_ns(*after) == grid_age_ns) {
    return {true,
            after->x_m,
            after->y_m,
            after->heading_rad,
            after->velocity_x_mps,
            after->velocity_y_mps};
  }
  if (after == observations.begin()) return {};
  const Observation& before = *std::prev(after);
  const uint64_t span_ns = age_ns(before) - age_ns(*after);
  if (span_ns > static_cast<uint64_t>(options_.max_interpolation_gap_ns)) return {};
  const double weight =
      static_cast<double>(age_ns(before) - grid_age_ns) / static_cast<double>(span_ns);
  const auto lerp = [weight](double a, double b) { return Lerp(a, b, weight); };
  return {true,
          lerp(before.x_m, after->x_m),
          lerp(before.y_m, after->y_m),
          InterpolateOptional(before.heading_rad, after->heading_rad,
                              [weight](double a, double b) { return LerpAngle(a, b, weight); }),
          InterpolateOptional(before.velocity_x_mps, after->velocity_x_mps, lerp),
          InterpolateOptional(before.velocity_y_mps, after->velocity_y_mps, lerp)};
}

std::vector<AgentInput> TrackHistories::Agents() const {
  std::vector<AgentInput> agents;
  agents.reserve(tracks_.size());
  for (const Track& track : tracks_) {
    AgentInput& agent = agents.emplace_back();
    agent.track_id = track.track_id;
    agent.object_type = track.object_type;
    agent.role = track.role;
    agent.history.reserve(kHistorySteps);
    for (int step = 0; step < kHistorySteps; ++step) {
      agent.history.push_back(
          Resample(track, static_cast<uint64_t>(kNowStep - step) * kGridStepNs));
    }
  }
  return agents;
}

int64_t TrackHistories::ApproximateBytes() const {
  // A hash node holds the key, the value and a next pointer; the id is held twice (track, key).
  constexpr size_t kIndexNodeBytes = sizeof(decltype(index_by_track_)::value_type) + sizeof(void*);
  size_t bytes = sizeof(*this) + tracks_.capacity() * sizeof(Track) +
                 index_by_track_.bucket_count() * sizeof(void*);
  for (const Track& track : tracks_) {
    bytes += track.observations.capacity() * sizeof(Observation) + 2 * track.track_id.capacity() +
             kIndexNodeBytes;
  }
  return static_cast<int64_t>(bytes);
}

}  // namespace hivt::scene
