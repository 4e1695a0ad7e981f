#include "serving/batch_policy.h"

#include <algorithm>
#include <cmath>

#include <absl/strings/str_cat.h>

namespace hivt::serving {
namespace {

// Weight of the newest batch in the running estimate: recent enough to follow load changes,
// smooth enough that one slow batch does not start dropping work.
constexpr double kEstimateWeight = 0.2;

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
        at_least_one(workers, "batching.workers"),
        at_least_one(prepare_threads, "batching.prepare_threads")}) {
    if (!status.ok()) return status;
  }
  if (max_batch_delay < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("batching.max_batch_delay_ms: must not be negative");
  }
  if (intra_op_threads < 0) {
    return absl::InvalidArgumentError("batching.intra_op_threads: must not be negative");
  }
  return absl::OkStatus();
}

int BatcherOptions::IntraOpThreads(int cores) const {
  if (intra_op_threads > 0) return intra_op_threads;
  return std::max(1, cores / workers);
}

BatchPolicy::BatchPolicy(const BatcherOptions& options) : options_(options) {}

bool BatchPolicy::Reserve(int scenes, int agents) {
  if (reserved_scenes_ + scenes > options_.max_queued_scenes ||
      reserved_agents_ + agents > options_.max_queued_agents) {
    return false;
  }
  reserved_scenes_ += scenes;
  reserved_agents_ += agents;
  return true;
}

void BatchPolicy::Unreserve(int scenes, int agents) {
  reserved_scenes_ -= scenes;
  reserved_agents_ -= agents;
}

void BatchPolicy::Add(QueuedScene scene) {
  queued_cost_agents_ += scene.cost.agents;
  enqueue_times_.insert(scene.enqueued_at);
  const Key key{scene.deadline, next_sequence_++};
  queue_.emplace(key, std::move(scene));
}

QueuedScene BatchPolicy::Remove(std::map<Key, QueuedScene>::iterator it) {
  QueuedScene scene = std::move(it->second);
  queue_.erase(it);
  enqueue_times_.erase(enqueue_times_.find(scene.enqueued_at));
  queued_cost_agents_ -= scene.cost.agents;
  Unreserve(1, scene.queued_agents);
  return scene;
}

std::optional<std::vector<QueuedScene>> BatchPolicy::TakeBatch(absl::Time now) {
  if (queue_.empty()) return std::nullopt;
  // The batch that would go now: a prefix of the queue in deadline order.
  int scenes = 0;
  int agents = 0;
  int lanes = 0;
  bool full = false;
  auto end = queue_.begin();
  for (; end != queue_.end(); ++end) {
    const SceneCost& cost = end->second.cost;
    const bool fits = scenes + 1 <= options_.max_batch_scenes &&
                      agents + cost.agents <= options_.max_batch_agents &&
                      lanes + cost.lane_segments <= options_.max_batch_lane_segments;
    if (!fits && scenes > 0) {
      full = true;
      break;
    }
    ++scenes;
    agents += cost.agents;
    lanes += cost.lane_segments;
    if (scenes == options_.max_batch_scenes) {
      full = true;
      ++end;
      break;
    }
  }
  const bool waited = *enqueue_times_.begin() + options_.max_batch_delay <= now;
  const absl::Time earliest_deadline = queue_.begin()->first.deadline;
  const bool urgent = earliest_deadline - batch_time_estimate_ - options_.max_batch_delay <= now;
  if (!(full || waited || urgent || flushing_)) return std::nullopt;
  std::vector<QueuedScene> batch;
  batch.reserve(scenes);
  while (queue_.begin() != end) batch.push_back(Remove(queue_.begin()));
  return batch;
}

std::vector<QueuedScene> BatchPolicy::TakeExpired(absl::Time now) {
  std::vector<QueuedScene> expired;
  while (!queue_.empty() && queue_.begin()->first.deadline <= now + batch_time_estimate_) {
    expired.push_back(Remove(queue_.begin()));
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
  const absl::Time earliest_deadline = queue_.begin()->first.deadline;
  std::optional<absl::Time> next;
  for (absl::Time candidate : {*enqueue_times_.begin() + options_.max_batch_delay,
                               earliest_deadline - batch_time_estimate_ - options_.max_batch_delay,
                               earliest_deadline - batch_time_estimate_}) {
    if (candidate > now && candidate != absl::InfiniteFuture() && (!next || candidate < *next)) {
      next = candidate;
    }
  }
  return next;
}

void BatchPolicy::ObserveBatchTime(absl::Duration duration) {
  if (!has_estimate_) {
    batch_time_estimate_ = duration;
    has_estimate_ = true;
    return;
  }
  batch_time_estimate_ =
      kEstimateWeight * duration + (1.0 - kEstimateWeight) * batch_time_estimate_;
}

absl::Duration BatchPolicy::RetryAfter() const {
  const int batches_ahead =
      (reserved_scenes_ + options_.max_batch_scenes - 1) / options_.max_batch_scenes;
  const absl::Duration wait =
      batch_time_estimate_ * batches_ahead / options_.workers + options_.max_batch_delay;
  return std::clamp(absl::Ceil(wait, absl::Milliseconds(1)), absl::Milliseconds(1),
                    absl::Seconds(10));
}

}  // namespace hivt::serving
