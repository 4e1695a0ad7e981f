// DynamicBatcher: groups scenes from concurrent requests into one RunBatch per model and device.
// Submit admits a request (or rejects it at once), Prepares its scenes on the CPU scheduler,
// queues them with the request's deadline in a BatchPolicy, and runs the batches the policy cuts
// on the device scheduler, at most `workers` at a time. Each request is answered exactly once:
// with its forecasts when all its scenes are back, or with the first error (DEADLINE_EXCEEDED
// before the model, CANCELLED, UNAVAILABLE while draining, or the predictor's error).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "common/clock.h"
#include "common/mutex.h"
#include "scene/scene_input.h"
#include "serving/batch_policy.h"
#include "serving/predictor.h"
#include "serving/scheduler.h"

namespace hivt::serving {

// Why the batcher answered a request without forecasts (a fixed metric label set).
enum class Rejection { kQueueFull, kDeadlineExceeded, kCancelled, kShuttingDown, kFailed };
inline constexpr int kNumRejections = 5;

// Receives the batcher's measurements; Metrics implements it. Calls come from the batcher's
// threads, some under its mutex, so implementations must be thread-safe, cheap and must not
// call back into the batcher.
class BatchObserver {
 public:
  virtual ~BatchObserver() = default;
  virtual void OnQueueDepth(int /*scenes*/, int /*agents*/) {}
  virtual void OnQueueWait(absl::Duration /*wait*/) {}  // per scene, prepared -> batch start
  virtual void OnBatch(int /*scenes*/, int /*agents*/, absl::Duration /*model_time*/) {}
  virtual void OnRejected(Rejection /*reason*/) {}  // per request
  // The batcher has had nothing to do for BatcherOptions::release_memory_after_idle and handed
  // freed memory back to the kernel. Not under the batcher's mutex.
  virtual void OnIdle() {}
};

// What the batcher does with work its estimate says would finish after its deadline.
enum class LateWork {
  kRefuse,  // DEADLINE_EXCEEDED at once (a call: its caller's deadline ends it anyway)
  // Run it, dropping it only if the deadline has passed before its batch starts (a session's
  // frame: the caller waits on, and a late forecast is still a forecast).
  kRun,
};

// The retry hint a RESOURCE_EXHAUSTED from Submit carries, if any.
std::optional<absl::Duration> RetryAfterOf(const absl::Status& status);

// The room a scene's input takes while it is queued: its agents, states, strings and inline map.
int64_t InputBytes(const scene::SceneInput& input);

// Thread-safe. The schedulers and the clock must outlive the batcher, and the schedulers must
// have run or dropped every task the batcher gave them before it is destroyed (stop them after
// Drain). An exception from the predictor or from a `done` callback never leaves a scheduler
// thread: the calls it concerns are answered INTERNAL and the batcher keeps serving.
class DynamicBatcher {
 public:
  using Done = std::function<void(absl::StatusOr<std::vector<scene::SceneForecast>>)>;
  using Ticket = uint64_t;
  static constexpr Ticket kNoTicket = 0;  // the request was answered inside Submit

  // `cpu` runs Prepare, the delay timers and the answers; `device` runs the batches.
  DynamicBatcher(Predictor& predictor, const BatcherOptions& options, Scheduler& cpu,
                 Scheduler& device, Clock& clock, BatchObserver& observer);
  DynamicBatcher(const DynamicBatcher&) = delete;
  DynamicBatcher& operator=(const DynamicBatcher&) = delete;
  ~DynamicBatcher();  // answers whatever is still outstanding with UNAVAILABLE

  // `done` runs exactly once: inline when the request is rejected at admission (then the
  // ticket is kNoTicket), else on a scheduler thread. `deadline` is on the batcher's clock.
  Ticket Submit(std::vector<scene::SceneInput> scenes, absl::Time deadline, Done done,
                LateWork late = LateWork::kRefuse);

  // The client gave up: its queued scenes leave the queue and `done` gets CANCELLED. A no-op
  // for a request already answered. Scenes already in a running batch finish unseen.
  void Cancel(Ticket ticket);

  // Stop accepting (Submit answers UNAVAILABLE) and send queued scenes without waiting for
  // company; then wait until every request is answered or `deadline` (wall clock) passes;
  // then answer what remains with UNAVAILABLE. Idempotent.
  void Drain(absl::Time deadline);
  // Drain's first and last steps, for tests that drive the schedulers themselves.
  void BeginDrain();
  void RejectOutstanding();

  int OutstandingRequests() const;

 private:
  struct Request {
    std::shared_ptr<const std::vector<scene::SceneInput>> inputs;
    std::vector<scene::SceneForecast> forecasts;
    int remaining = 0;         // scenes not yet back from a batch
    int remaining_agents = 0;  // their input agents
    absl::Time deadline;
    bool probe = false;  // see QueuedScene::probe
    Done done;
  };
  using Deferred = std::vector<std::function<void()>>;  // run after mu_ is released

  // Why `scenes`/`agents`/`bytes` due by `deadline` cannot be admitted now, or OK; sets
  // `*probe` when admitted only to refresh a stale estimate.
  absl::Status Admit(int scenes, int agents, int64_t bytes, absl::Time deadline, absl::Time now,
                     LateWork late, bool* probe, Rejection* reason)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void PrepareScene(Ticket ticket, int index,
                    const std::shared_ptr<const std::vector<scene::SceneInput>>& inputs);
  void RunBatch(std::vector<QueuedScene> batch);
  void OnTimer(const std::shared_ptr<Scheduler::TaskId>& id);
  // Drops expired scenes, starts ready batches while workers are free, arms the timer.
  void Pump(absl::Time now, Deferred* deferred) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Fail(Ticket ticket, const absl::Status& status, Rejection reason, Deferred* deferred)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void CancelTimer() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Arms the idle check once the last request is answered.
  void NoteIdle(absl::Time now) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void OnIdleCheck(uint64_t generation);
  static void RunDeferred(Deferred& deferred);

  Predictor& predictor_;
  const BatcherOptions options_;
  Scheduler& cpu_;
  Scheduler& device_;
  Clock& clock_;
  BatchObserver& observer_;

  // Guards everything below. Held for queue decisions and to hand tasks to the schedulers
  // (which only enqueue); never across Prepare, RunBatch or a Done callback.
  mutable hivt::Mutex mu_;
  BatchPolicy policy_ ABSL_GUARDED_BY(mu_);
  std::unordered_map<Ticket, Request> requests_ ABSL_GUARDED_BY(mu_);
  Ticket next_ticket_ ABSL_GUARDED_BY(mu_) = 1;
  int running_batches_ ABSL_GUARDED_BY(mu_) = 0;
  bool accepting_ ABSL_GUARDED_BY(mu_) = true;
  std::optional<Scheduler::TaskId> timer_id_ ABSL_GUARDED_BY(mu_);
  absl::Time timer_at_ ABSL_GUARDED_BY(mu_);
  absl::Time last_batch_end_ ABSL_GUARDED_BY(mu_) = absl::InfinitePast();
  // Counts busy periods: an idle check armed in one is void once another has begun.
  uint64_t busy_generation_ ABSL_GUARDED_BY(mu_) = 0;
  bool idle_check_armed_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace hivt::serving
