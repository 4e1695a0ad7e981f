// BatchPolicy: the batcher's decisions without its threads. It owns the queue of prepared scenes
// and answers "is a batch ready at time t?", "which scenes can no longer meet their deadline?"
// and "is there room for this request?"; it never reads a clock or starts a thread.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <vector>

#include <absl/status/status.h>
#include <absl/time/time.h>

#include "serving/predictor.h"

namespace hivt::serving {

struct BatcherOptions {
  // Batch limits: a batch is cut as soon as the next scene (earliest deadline first) would
  // exceed one of these. A single scene over a limit still runs, alone.
  int max_batch_scenes = 16;            // scenes per forward pass; 1 turns batching off
  int max_batch_agents = 4096;          // model nodes per forward (memory grows with them)
  int max_batch_lane_segments = 65536;  // map vectors per forward
  // How long the oldest queued scene may wait for company before a partial batch goes out.
  absl::Duration max_batch_delay = absl::Milliseconds(2);
  // Backpressure: admitted but unfinished work (preparing or queued) is bounded by these;
  // beyond them Submit answers RESOURCE_EXHAUSTED at once with a retry hint.
  int max_queued_scenes = 512;
  int max_queued_agents = 65536;
  int workers = 1;          // batches running at once per model and device
  int prepare_threads = 2;  // CPU threads for Prepare (map lookup, features)
  // libtorch intra-op threads per worker; 0 picks cores / workers, so workers × threads ≤ cores.
  int intra_op_threads = 0;

  absl::Status Validate() const;
  // The intra-op thread count to configure on a machine with `cores` cores.
  int IntraOpThreads(int cores) const;
};

// One prepared scene waiting for a batch.
struct QueuedScene {
  uint64_t request_id = 0;
  int index = 0;          // position of the scene in its request
  SceneCost cost;         // from PreparedScene::Cost()
  int queued_agents = 0;  // what admission counted for this scene (its input agents)
  absl::Time deadline = absl::InfiniteFuture();
  absl::Time enqueued_at;
  std::unique_ptr<PreparedScene> prepared;
};

// Thread-compatible: DynamicBatcher calls it under its mutex.
class BatchPolicy {
 public:
  explicit BatchPolicy(const BatcherOptions& options);

  // Admission: reserves room for `scenes` scenes with `agents` agents in all; false when the
  // queue bounds would be exceeded (nothing is reserved then).
  bool Reserve(int scenes, int agents);
  // Returns the room of a reserved scene that will never be Added (prepare failed, cancelled).
  void Unreserve(int scenes, int agents);
  // Queues a reserved, prepared scene. Every Take* below returns the room of what it takes.
  void Add(QueuedScene scene);

  // The next batch in earliest-deadline-first order, when one is ready at `now`: it is full
  // (the next scene does not fit), the oldest scene has waited max_batch_delay, waiting longer
  // would make the earliest deadline unreachable, or the policy is flushing.
  std::optional<std::vector<QueuedScene>> TakeBatch(absl::Time now);
  // Scenes whose deadline has passed or falls within one estimated batch time of `now`.
  std::vector<QueuedScene> TakeExpired(absl::Time now);
  // Every queued scene of one request (cancelled or failed).
  std::vector<QueuedScene> TakeRequest(uint64_t request_id);
  // The earliest time after `now` at which TakeBatch or TakeExpired may answer differently
  // without a new Add; nullopt when the queue is empty.
  std::optional<absl::Time> NextDecisionTime(absl::Time now) const;

  // While flushing (draining), every queued scene is ready at once.
  void SetFlushing(bool flushing) { flushing_ = flushing; }

  // The running estimate of a batch's duration, an exponential moving average.
  void ObserveBatchTime(absl::Duration duration);
  absl::Duration BatchTimeEstimate() const { return batch_time_estimate_; }
  // How long a rejected caller should wait: the time to work off the current queue.
  absl::Duration RetryAfter() const;

  int QueuedScenes() const { return static_cast<int>(queue_.size()); }  // prepared, waiting
  int QueuedAgents() const { return queued_cost_agents_; }
  int ReservedScenes() const { return reserved_scenes_; }  // admitted and not yet taken
  int ReservedAgents() const { return reserved_agents_; }

 private:
  struct Key {
    absl::Time deadline;
    uint64_t sequence;  // arrival order breaks deadline ties
    bool operator<(const Key& other) const {
      return deadline != other.deadline ? deadline < other.deadline : sequence < other.sequence;
    }
  };
  QueuedScene Remove(std::map<Key, QueuedScene>::iterator it);

  const BatcherOptions options_;
  std::map<Key, QueuedScene> queue_;         // earliest deadline first
  std::multiset<absl::Time> enqueue_times_;  // the oldest scene's wait starts the delay
  uint64_t next_sequence_ = 0;
  int queued_cost_agents_ = 0;
  int reserved_scenes_ = 0;
  int reserved_agents_ = 0;
  bool flushing_ = false;
  bool has_estimate_ = false;
  absl::Duration batch_time_estimate_ = absl::ZeroDuration();
};

}  // namespace hivt::serving
