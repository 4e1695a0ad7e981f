#include "serving/batch_policy.h"

#include <algorithm>
#include <cmath>

#include <absl/strings/str_cat.h>

namespace hivt::serving {
namespace {

// How much an observation's weight shrinks with each newer one: recent enough to follow load
// changes, smooth enough that one slow batch does not start dropping work.
constexpr double kObservationDecay = 0.8;

int BatchesFor(int scenes, int max_batch_scenes) {
  return (scenes + max_batch_scenes - 1) / max_batch_scenes;
}

}  // namespace

absl::Status BatcherOptions::Validate() const {
  auto at_least_one = [](int value, const char* key) {
    return value >= 1 ? absl::OkStatus()
                      : absl::InvalidArgumentError(absl::StrCat(key, ": must be at least 1"));
  };
  for (const absl::Status& status :
       {at_least_one(max_batch_scenes, "batching.max_batch_scenes"),
        at_least_one(max_batch_agents, "batching.max_batch_agents"),
        at_least_one(max_batch_lane_segments, "batching.max_batch_lane_segments"),
        at_least_one(max_queued_scenes, "batching.max_queued_scenes"),
        at_least_one(max_queued_agents, "batching.max_queued_agents"),
        at_least_one(workers, "batching.workers")}) {
    if (!status.ok()) return status;
  }
  if (max_batch_delay < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("batching.max_batch_delay_ms: must not be negative");
  }
  if (max_queued_bytes < (int64_t{1} << 20)) {
    return absl::InvalidArgumentError("batching.max_queued_mb: must be at least 1");
  }
  if (fairness_window <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError("batching.fairness_window_ms: must be positive");
  }
  return absl::OkStatus();
}

void BatchCostModel::Observe(int agents, absl::Duration duration) {
  const double x = agents;
  const double y = absl::ToDoubleSeconds(duration);
  weight_ = kObservationDecay * weight_ + 1.0;
  sum_x_ = kObservationDecay * sum_x_ + x;
  sum_y_ = kObservationDecay * sum_y_ + y;
  sum_xx_ = kObservationDecay * sum_xx_ + x * x;
  sum_xy_ = kObservationDecay * sum_xy_ + x * y;
  const double mean_x = sum_x_ / weight_;
  const double mean_y = sum_y_ / weight_;
  const double var_x = sum_xx_ / weight_ - mean_x * mean_x;
  const double cov_xy = sum_xy_ / weight_ - mean_x * mean_y;
  if (var_x > 1e-6 * (mean_x * mean_x + 1.0)) {
    per_agent_s_ = cov_xy / var_x;
    per_batch_s_ = mean_y - per_agent_s_ * mean_x;
  } else if (mean_x > 0.0) {
    // Batches of one size only: proportional to the agents, so that smaller work is not taken
    // for as slow as the batches seen (the mistake that would refuse every small call).
    per_agent_s_ = mean_y / mean_x;
    per_batch_s_ = 0.0;
  } else {
    per_agent_s_ = 0.0;
    per_batch_s_ = mean_y;
  }
  // Noise can tilt the fit below zero; the nearest fit with both parts non-negative.
  if (per_agent_s_ < 0.0) {
    per_agent_s_ = 0.0;
    per_batch_s_ = mean_y;
  } else if (per_batch_s_ < 0.0) {
    per_batch_s_ = 0.0;
    per_agent_s_ = sum_xx_ > 0.0 ? sum_xy_ / sum_xx_ : 0.0;
  }
}

absl::Duration BatchCostModel::Estimate(int batches, int agents) const {
  return absl::Seconds(per_batch_s_ * batches + per_agent_s_ * agents);
}

BatchPolicy::BatchPolicy(const BatcherOptions& options) : options_(options) {}

bool BatchPolicy::Reserve(int scenes, int agents, int64_t bytes) {
  if (reserved_scenes_ + scenes > options_.max_queued_scenes ||
      reserved_agents_ + agents > options_.max_queued_agents ||
      reserved_bytes_ + bytes > options_.max_queued_bytes) {
    return false;
  }
  reserved_scenes_ += scenes;
  reserved_agents_ += agents;
  reserved_bytes_ += bytes;
  return true;
}

void BatchPolicy::Unreserve(int scenes, int agents, int64_t bytes) {
  reserved_scenes_ -= scenes;
  reserved_agents_ -= agents;
  reserved_bytes_ -= bytes;
}

void BatchPolicy::Add(QueuedScene scene) {
  queued_cost_agents_ += scene.cost.agents;
  enqueue_times_.insert(scene.enqueued_at);
  const Key key{std::min(scene.deadline, scene.enqueued_at + options_.fairness_window),
                next_sequence_++};
  queue_.emplace(key, std::move(scene));
}

QueuedScene BatchPolicy::Remove(Queue::iterator it) {
  QueuedScene scene = std::move(it->second);
  queue_.erase(it);
  enqueue_times_.erase(enqueue_times_.find(scene.enqueued_at));
  queued_cost_agents_ -= scene.cost.agents;
  Unreserve(1, scene.queued_agents, scene.queued_bytes);
  return scene;
}

BatchPolicy::Prefix BatchPolicy::NextPrefix() const {
  Prefix prefix;
  if (queue_.empty()) return prefix;
  const int model_key = queue_.begin()->second.model_key;
  int lanes = 0;
  for (auto it = queue_.begin(); it != queue_.end(); ++it) {
    const QueuedScene& scene = it->second;
    if (scene.model_key != model_key) continue;
    const bool fits = prefix.scenes + 1 <= options_.max_batch_scenes &&
                      prefix.agents + scene.cost.agents <= options_.max_batch_agents &&
                      lanes + scene.cost.lane_segments <= options_.max_batch_lane_segments;
    if (!fits && prefix.scenes > 0) {
      prefix.full = true;
      break;
    }
    prefix.members.push_back(it);
    ++prefix.scenes;
    prefix.agents += scene.cost.agents;
    lanes += scene.cost.lane_segments;
    prefix.earliest_deadline = std::min(prefix.earliest_deadline, scene.deadline);
    if (prefix.scenes == options_.max_batch_scenes) {
      prefix.full = true;
      break;
    }
  }
  return prefix;
}

std::optional<std::vector<QueuedScene>> BatchPolicy::TakeBatch(absl::Time now) {
  if (queue_.empty()) return std::nullopt;
  const Prefix prefix = NextPrefix();
  const bool waited = *enqueue_times_.begin() + options_.max_batch_delay <= now;
  const bool urgent =
      prefix.earliest_deadline - cost_.Estimate(1, prefix.agents) - options_.max_batch_delay <= now;
  if (!(prefix.full || waited || urgent || flushing_)) return std::nullopt;
  std::vector<QueuedScene> batch;
  batch.reserve(prefix.scenes);
  for (const Queue::const_iterator member : prefix.members) {
    batch.push_back(Remove(queue_.erase(member, member)));
  }
  return batch;
}

absl::Time BatchPolicy::ExpiryPoint(const QueuedScene& scene) const {
  if (scene.probe) return scene.deadline;
  return scene.deadline - cost_.Estimate(1, scene.cost.agents);
}

bool BatchPolicy::Expired(const QueuedScene& scene, absl::Time now) const {
  return ExpiryPoint(scene) <= now;
}

std::vector<QueuedScene> BatchPolicy::TakeExpired(absl::Time now) {
  std::vector<QueuedScene> expired;
  // Each scene's cost differs, so expiry is not monotonic in the queue's order: scan it all.
  for (auto it = queue_.begin(); it != queue_.end();) {
    auto next = std::next(it);
    if (Expired(it->second, now)) expired.push_back(Remove(it));
    it = next;
  }
  return expired;
}

std::vector<QueuedScene> BatchPolicy::TakeRequest(uint64_t request_id) {
  std::vector<QueuedScene> taken;
  for (auto it = queue_.begin(); it != queue_.end();) {
    if (it->second.request_id == request_id) {
      auto next = std::next(it);
      taken.push_back(Remove(it));
      it = next;
    } else {
      ++it;
    }
  }
  return taken;
}

std::optional<absl::Time> BatchPolicy::NextDecisionTime(absl::Time now) const {
  if (queue_.empty()) return std::nullopt;
  std::optional<absl::Time> next;
  const auto consider = [&next, now](absl::Time candidate) {
    if (candidate > now && candidate != absl::InfiniteFuture() && (!next || candidate < *next)) {
      next = candidate;
    }
  };
  consider(*enqueue_times_.begin() + options_.max_batch_delay);
  const Prefix prefix = NextPrefix();
  consider(prefix.earliest_deadline - cost_.Estimate(1, prefix.agents) - options_.max_batch_delay);
  for (const auto& [key, scene] : queue_) consider(ExpiryPoint(scene));
  return next;
}

absl::Duration BatchPolicy::EstimateWork(int scenes, int agents) const {
  return cost_.Estimate(BatchesFor(scenes, options_.max_batch_scenes), agents);
}

absl::Duration BatchPolicy::EstimateCompletion(int ahead_scenes, int ahead_agents, int own_scenes,
                                               int own_agents) const {
  const absl::Duration own = EstimateWork(own_scenes, own_agents);
  const absl::Duration all = EstimateWork(ahead_scenes + own_scenes, ahead_agents + own_agents);
  return std::max(absl::ZeroDuration(), all - own) / options_.workers + own;
}

absl::Duration BatchPolicy::RetryAfter() const {
  const absl::Duration wait = EstimateWork(reserved_scenes_, reserved_agents_) / options_.workers +
                              options_.max_batch_delay;
  return std::clamp(absl::Ceil(wait, absl::Milliseconds(1)), absl::Milliseconds(1),
                    absl::Seconds(10));
}

}  // namespace hivt::serving
