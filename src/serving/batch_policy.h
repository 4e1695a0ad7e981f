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
  // Earliest deadline first, with one exception so that calls without a (near) deadline are not
  // starved by a steady stream of calls with one: a scene is served as if its deadline were at
  // most this long after it was queued.
  absl::Duration fairness_window = absl::Seconds(1);
  // Backpressure: admitted but unfinished work (preparing or queued) is bounded by these;
  // beyond them Submit answers RESOURCE_EXHAUSTED at once with a retry hint.
  int max_queued_scenes = 512;
  int max_queued_agents = 65536;
  int64_t max_queued_bytes = int64_t{512} << 20;  // the scenes' inputs, inline maps included
  // The batcher hands freed heap memory back once it has been idle this long after a burst.
  absl::Duration release_memory_after_idle = absl::Seconds(1);
  // An idle server whose newest batch is older than this admits a call even when the estimate
  // says it cannot make its deadline: the estimate may be stale, and a refused call would never
  // refresh it.
  absl::Duration stale_estimate_after = absl::Seconds(1);
  int workers = 1;  // batches running at once per model and device

  absl::Status Validate() const;
};

// The time a batch takes, fitted from the batches that ran: a fixed part per batch plus a part
// per agent (model node), by exponentially weighted least squares so that it follows load
// changes. One batch of 16 scenes says little about a batch of one, so admission asks for the
// cost of the work at hand rather than of "a batch".
class BatchCostModel {
 public:
  void Observe(int agents, absl::Duration duration);
  // `batches` batches holding `agents` agents in all; zero before the first observation.
  absl::Duration Estimate(int batches, int agents) const;
  bool HasObservations() const { return weight_ > 0.0; }
  double per_batch_s() const { return per_batch_s_; }
  double per_agent_s() const { return per_agent_s_; }

 private:
  // Exponentially weighted sums of 1, x, y, x², xy over the observations (x agents, y seconds).
  double weight_ = 0.0, sum_x_ = 0.0, sum_y_ = 0.0, sum_xx_ = 0.0, sum_xy_ = 0.0;
  double per_batch_s_ = 0.0;
  double per_agent_s_ = 0.0;
};

// One prepared scene waiting for a batch.
struct QueuedScene {
  uint64_t request_id = 0;
  int index = 0;             // position of the scene in its request
  SceneCost cost;            // from PreparedScene::Cost()
  int model_key = 0;         // from PreparedScene::ModelKey(): a batch holds one key
  int queued_agents = 0;     // what admission counted for this scene (its input agents)
  int64_t queued_bytes = 0;  // what admission counted for this scene (its input's size)
  absl::Time deadline = absl::InfiniteFuture();
  // Dropped only once its deadline has passed, whatever the estimate: admitted on an idle server
  // whose estimate had gone stale (so that it runs and refreshes it), or submitted as
  // LateWork::kRun.
  bool probe = false;
  absl::Time enqueued_at;
  std::unique_ptr<PreparedScene> prepared;
};

// Thread-compatible: DynamicBatcher calls it under its mutex.
class BatchPolicy {
 public:
  explicit BatchPolicy(const BatcherOptions& options);

  // Admission: reserves room for `scenes` scenes with `agents` agents and `bytes` of input in
  // all; false when the queue bounds would be exceeded (nothing is reserved then).
  bool Reserve(int scenes, int agents, int64_t bytes);
  // Returns the room of reserved scenes that will never be Added (prepare failed, cancelled).
  void Unreserve(int scenes, int agents, int64_t bytes);
  // Queues a reserved, prepared scene. Every Take* below returns the room of what it takes.
  void Add(QueuedScene scene);

  // The next batch in earliest-deadline-first order, of the most urgent scene's model key (scenes
  // of other keys wait for their own batch), when one is ready at `now`: it is full (the next
  // scene of that key does not fit), the oldest scene has waited max_batch_delay, waiting longer
  // would make the earliest deadline unreachable, or the policy is flushing.
  std::optional<std::vector<QueuedScene>> TakeBatch(absl::Time now);
  // Scenes whose deadline has passed, or falls before the end of a batch of that scene alone
  // started at `now` (not for probes).
  std::vector<QueuedScene> TakeExpired(absl::Time now);
  // Every queued scene of one request (cancelled or failed).
  std::vector<QueuedScene> TakeRequest(uint64_t request_id);
  // The earliest time after `now` at which TakeBatch or TakeExpired may answer differently
  // without a new Add; nullopt when the queue is empty.
  std::optional<absl::Time> NextDecisionTime(absl::Time now) const;

  // While flushing (draining), every queued scene is ready at once.
  void SetFlushing(bool flushing) { flushing_ = flushing; }

  // A batch of `agents` agents ran for `duration`.
  void ObserveBatch(int agents, absl::Duration duration) { cost_.Observe(agents, duration); }
  const BatchCostModel& Cost() const { return cost_; }
  // The estimated time to run `scenes` scenes of `agents` agents, cut into batches.
  absl::Duration EstimateWork(int scenes, int agents) const;
  // When work of `own_scenes`/`own_agents` would be answered if it were queued behind
  // `ahead_scenes`/`ahead_agents` (the work admitted before it that is due no later), spread over
  // the workers.
  absl::Duration EstimateCompletion(int ahead_scenes, int ahead_agents, int own_scenes,
                                    int own_agents) const;
  // How long a rejected caller should wait: the time to work off the current queue.
  absl::Duration RetryAfter() const;

  int QueuedScenes() const { return static_cast<int>(queue_.size()); }  // prepared, waiting
  int QueuedAgents() const { return queued_cost_agents_; }
  int ReservedScenes() const { return reserved_scenes_; }  // admitted and not yet taken
  int ReservedAgents() const { return reserved_agents_; }
  int64_t ReservedBytes() const { return reserved_bytes_; }

 private:
  struct Key {
    absl::Time deadline;
    uint64_t sequence;  // arrival order breaks deadline ties
    bool operator<(const Key& other) const {
      return deadline != other.deadline ? deadline < other.deadline : sequence < other.sequence;
    }
  };
  using Queue = std::map<Key, QueuedScene>;
  // The batch that would go now: the first scenes in queue order that share the first scene's
  // model key.
  struct Prefix {
    std::vector<Queue::const_iterator> members;
    int scenes = 0;
    int agents = 0;
    bool full = false;
    absl::Time earliest_deadline = absl::InfiniteFuture();
  };
  Prefix NextPrefix() const;
  bool Expired(const QueuedScene& scene, absl::Time now) const;
  absl::Time ExpiryPoint(const QueuedScene& scene) const;
  QueuedScene Remove(Queue::iterator it);

  const BatcherOptions options_;
  Queue queue_;  // earliest deadline first (capped by the fairness window)
  std::multiset<absl::Time> enqueue_times_;  // the oldest scene's wait starts the delay
  uint64_t next_sequence_ = 0;
  int queued_cost_agents_ = 0;
  int reserved_scenes_ = 0;
  int reserved_agents_ = 0;
  int64_t reserved_bytes_ = 0;
  bool flushing_ = false;
  BatchCostModel cost_;
};

}  // namespace hivt::serving
