#include "scene/mode_ids.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string_view>
#include <tuple>
#include <unordered_set>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"

namespace hivt::scene {
namespace {

using Points = std::vector<std::array<double, 2>>;

constexpr double kNoOverlap = std::numeric_limits<double>::infinity();

// Where the new forecast's point j falls on the previous forecast's time axis: between previous
// points j + whole_steps and the next, `fraction` of the way.
struct TimeShift {
  uint64_t whole_steps = 0;
  double fraction = 0.0;
};

TimeShift ShiftOf(uint64_t elapsed_ns) {
  const uint64_t step_ns = static_cast<uint64_t>(kForecastStepNs);
  return {elapsed_ns / step_ns,
          static_cast<double>(elapsed_ns % step_ns) / static_cast<double>(step_ns)};
}

// The mean distance between `current` and `previous` evaluated at the same times, or kNoOverlap
// when they share none.
double MeanDistance(const Points& current, const Points& previous, TimeShift shift) {
  const uint64_t previous_size = previous.size();
  // Interpolating needs the point after, too.
  const uint64_t needed_after = shift.fraction > 0.0 ? 1 : 0;
  if (shift.whole_steps + needed_after >= previous_size) return kNoOverlap;
  const size_t overlap =
      std::min<uint64_t>(current.size(), previous_size - shift.whole_steps - needed_after);
  if (overlap == 0) return kNoOverlap;
  double sum_m = 0.0;
  for (size_t j = 0; j < overlap; ++j) {
    const std::array<double, 2>& before = previous[j + shift.whole_steps];
    const std::array<double, 2>& after = previous[j + shift.whole_steps + needed_after];
    const double x_m = before[0] + (after[0] - before[0]) * shift.fraction;
    const double y_m = before[1] + (after[1] - before[1]) * shift.fraction;
    sum_m += std::hypot(current[j][0] - x_m, current[j][1] - y_m);
  }
  return sum_m / static_cast<double>(overlap);
}

absl::Status InvalidPrevious(size_t agent, absl::string_view rest, absl::string_view what) {
  return InvalidArgument(ErrorReason::kInvalidRequest,
                         absl::StrCat("open.previous_forecast.agents[", agent, "]", rest), what);
}

}  // namespace

absl::Status ModeIdOptions::Validate() const {
  if (!std::isfinite(match_threshold_m) || match_threshold_m < 0.0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "sessions.mode_match_threshold_m: must be a finite, non-negative distance, got ",
        match_threshold_m));
  }
  return absl::OkStatus();
}

ModeIdTracker::ModeIdTracker(const ModeIdOptions& options) : options_(options) {}

bool ModeIdTracker::Assign(int64_t timestamp_ns, std::vector<AgentForecast>& agents) {
  size_t num_modes = 0;
  for (const AgentForecast& agent : agents) num_modes += agent.modes.size();
  if (num_modes > std::numeric_limits<uint32_t>::max() - last_id_) {
    // Out of ids: restart numbering, and say so by continuing nothing.
    previous_.clear();
    last_id_ = 0;
    has_previous_ = false;
  }
  const bool continues = has_previous_;
  // A timestamp not after the previous one overlaps nothing (and must not wrap the difference).
  const bool overlaps = continues && timestamp_ns > previous_timestamp_ns_;
  const uint64_t elapsed_ns =
      overlaps ? static_cast<uint64_t>(timestamp_ns) - static_cast<uint64_t>(previous_timestamp_ns_)
               : 0;
  ++generation_;
  for (AgentForecast& agent : agents) {
    PreviousAgent& entry = previous_.try_emplace(agent.track_id).first->second;
    // A track id repeated within this call matches against nothing rather than its twin.
    const bool usable = overlaps && entry.generation != generation_;
    AssignAgent(usable ? &entry : nullptr, elapsed_ns, agent);
    Remember(agent, entry);
    entry.generation = generation_;
  }
  ForgetAbsent();
  has_previous_ = true;
  previous_timestamp_ns_ = timestamp_ns;
  return continues;
}

void ModeIdTracker::AssignAgent(const PreviousAgent* previous, uint64_t elapsed_ns,
                                AgentForecast& agent) {
  for (ForecastMode& mode : agent.modes) mode.mode_id = 0;
  if (previous != nullptr && !previous->modes.empty()) {
    const TimeShift shift = ShiftOf(elapsed_ns);
    pairs_.clear();
    for (size_t n = 0; n < agent.modes.size(); ++n) {
      for (size_t p = 0; p < previous->modes.size(); ++p) {
        const double distance_m =
            MeanDistance(agent.modes[n].points_m, previous->modes[p].points_m, shift);
        // Written so that NaN never matches.
        if (distance_m <= options_.match_threshold_m) {
          pairs_.push_back({distance_m, static_cast<int>(n), static_cast<int>(p)});
        }
      }
    }
    std::sort(pairs_.begin(), pairs_.end(), [](const Pair& a, const Pair& b) {
      return std::tie(a.distance_m, a.new_rank, a.previous_rank) <
             std::tie(b.distance_m, b.new_rank, b.previous_rank);
    });
    previous_taken_.assign(previous->modes.size(), false);
    for (const Pair& pair : pairs_) {
      ForecastMode& mode = agent.modes[pair.new_rank];
      if (mode.mode_id != 0 || previous_taken_[pair.previous_rank]) continue;
      mode.mode_id = previous->modes[pair.previous_rank].mode_id;
      previous_taken_[pair.previous_rank] = true;
    }
  }
  for (ForecastMode& mode : agent.modes) {
    if (mode.mode_id == 0) mode.mode_id = FreshId();
  }
}

uint32_t ModeIdTracker::FreshId() { return static_cast<uint32_t>(++last_id_); }

void ModeIdTracker::Remember(const AgentForecast& agent, PreviousAgent& previous) {
  previous.modes.resize(agent.modes.size());
  for (size_t i = 0; i < agent.modes.size(); ++i) {
    previous.modes[i].mode_id = agent.modes[i].mode_id;
    previous.modes[i].points_m.assign(agent.modes[i].points_m.begin(),
                                      agent.modes[i].points_m.end());
  }
}

void ModeIdTracker::ForgetAbsent() {
  for (auto it = previous_.begin(); it != previous_.end();) {
    it = it->second.generation == generation_ ? std::next(it) : previous_.erase(it);
  }
}

absl::Status ModeIdTracker::Seed(int64_t timestamp_ns, const std::vector<AgentForecast>& agents) {
  std::unordered_set<std::string_view> track_ids;
  uint64_t highest_id = last_id_;
  for (size_t i = 0; i < agents.size(); ++i) {
    const AgentForecast& agent = agents[i];
    if (!track_ids.insert(agent.track_id).second) {
      return InvalidPrevious(i, ".track_id", absl::StrCat("\"", agent.track_id, "\" repeated"));
    }
    std::unordered_set<uint32_t> mode_ids;
    for (size_t j = 0; j < agent.modes.size(); ++j) {
      const ForecastMode& mode = agent.modes[j];
      const std::string trajectory = absl::StrCat(".trajectories[", j, "]");
      if (mode.mode_id == 0) {
        return InvalidPrevious(i, trajectory + ".mode_id", "missing (mode ids are >= 1)");
      }
      if (!mode_ids.insert(mode.mode_id).second) {
        return InvalidPrevious(i, trajectory + ".mode_id",
                               absl::StrCat(mode.mode_id, " repeated within the agent"));
      }
      if (mode.points_m.empty()) return InvalidPrevious(i, trajectory + ".points", "no points");
      highest_id = std::max<uint64_t>(highest_id, mode.mode_id);
    }
  }
  ++generation_;
  for (const AgentForecast& agent : agents) {
    PreviousAgent& entry = previous_[agent.track_id];
    Remember(agent, entry);
    entry.generation = generation_;
  }
  ForgetAbsent();
  last_id_ = highest_id;
  has_previous_ = true;
  previous_timestamp_ns_ = timestamp_ns;
  return absl::OkStatus();
}

void ModeIdTracker::Forget(const std::string& track_id) { previous_.erase(track_id); }

int64_t ModeIdTracker::ApproximateBytes() const {
  size_t bytes = sizeof(*this) + previous_.bucket_count() * sizeof(void*) +
                 pairs_.capacity() * sizeof(Pair) + previous_taken_.capacity() / 8;
  for (const auto& [track_id, agent] : previous_) {
    // A node holds the key, the value and the next pointer.
    bytes += sizeof(std::pair<const std::string, PreviousAgent>) + sizeof(void*) +
             track_id.capacity() + agent.modes.capacity() * sizeof(PreviousMode);
    for (const PreviousMode& mode : agent.modes) {
      bytes += mode.points_m.capacity() * sizeof(std::array<double, 2>);
    }
  }
  return static_cast<int64_t>(bytes);
}

}  // namespace hivt::scene
