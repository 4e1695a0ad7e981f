// ModeIdTracker: a planner session's stable mode ids (docs/api.md 5.2 "Modes"). A new mode keeps
// the id of the previous answer's mode it continues, matched one to one by mean distance.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <absl/status/status.h>

#include "scene/scene_input.h"

namespace hivt::scene {

// Forecast points are 0.1 s apart; the first is 0.1 s after the forecast's timestamp.
inline constexpr int64_t kForecastStepNs = 100'000'000;

struct ModeIdOptions {
  // sessions.mode_match_threshold_m: the most mean distance at which a mode continues one of the
  // previous answer. 2 m is the miss threshold of the forecast metrics: a mode that moved further
  // is a different hypothesis.
  double match_threshold_m = 2.0;
  absl::Status Validate() const;
};

// Assigns ForecastMode::mode_id frame by frame. Thread-compatible: one per session, called by
// whoever answers that session's frames.
class ModeIdTracker {
 public:
  explicit ModeIdTracker(const ModeIdOptions& options);

  // Sets mode_id on every mode of `agents`, the forecast at `timestamp_ns` (mode points at
  // timestamp_ns + (j+1) * kForecastStepNs). Each agent's modes are matched one to one to the
  // previous answer's modes of the same track id: a new mode's points are compared with the
  // previous trajectory at the same absolute times (linear interpolation between its points;
  // only times both cover count) by mean Euclidean distance. Pairs are taken smallest distance
  // first (ties: new rank, then previous rank); a pair within the threshold keeps the previous
  // id, every other mode gets a fresh one. A timestamp not after the previous answer's overlaps
  // nothing, so all ids are fresh. Ids are >= 1 and never repeat within the tracker's life; only
  // when the 32-bit ids run out does numbering restart at 1, with nothing continued.
  // Returns true when the ids continue a previous answer (Assign or Seed before, and no restart).
  // The agents of this call become the previous answer; agents absent now are forgotten.
  bool Assign(int64_t timestamp_ns, std::vector<AgentForecast>& agents);

  // Takes `agents` with their mode ids (e.g. the caller's last forecast, after a reconnect) as
  // the previous answer at `timestamp_ns`; fresh ids start above every id seen. INVALID_ARGUMENT
  // naming open.previous_forecast.agents[i]... for a repeated track id, a mode id of 0, an id
  // repeated within an agent or a mode without points; the tracker is unchanged then.
  absl::Status Seed(int64_t timestamp_ns, const std::vector<AgentForecast>& agents);

  // A restarted track: its next modes get fresh ids.
  void Forget(const std::string& track_id);

  int64_t ApproximateBytes() const;

 private:
  struct PreviousMode {
    uint32_t mode_id = 0;
    std::vector<std::array<double, 2>> points_m;
  };
  struct PreviousAgent {
    uint64_t generation = 0;  // the Assign or Seed that wrote it
    std::vector<PreviousMode> modes;
  };
  struct Pair {
    double distance_m = 0.0;
    int new_rank = 0;
    int previous_rank = 0;
  };

  // Matches `agent`'s modes against `previous` (none: all fresh), `elapsed_ns` after it.
  void AssignAgent(const PreviousAgent* previous, uint64_t elapsed_ns, AgentForecast& agent);
  uint32_t FreshId();
  // Overwrites `previous` with `agent`'s modes, reusing its buffers.
  static void Remember(const AgentForecast& agent, PreviousAgent& previous);
  // Drops the agents not written by the current generation.
  void ForgetAbsent();

  ModeIdOptions options_;
  bool has_previous_ = false;
  int64_t previous_timestamp_ns_ = 0;
  uint64_t generation_ = 0;
  uint64_t last_id_ = 0;  // the highest id handed out or seeded
  std::unordered_map<std::string, PreviousAgent> previous_;
  // Scratch of AssignAgent, kept so that frames allocate nothing once warm.
  std::vector<Pair> pairs_;
  std::vector<bool> previous_taken_;
};

}  // namespace hivt::scene
