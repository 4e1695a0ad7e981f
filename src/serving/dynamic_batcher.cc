#include "serving/dynamic_batcher.h"

#include <algorithm>
#include <exception>
#include <set>
#include <utility>

#include <absl/strings/cord.h>
#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/heap.h"

namespace hivt::serving {
namespace {

constexpr absl::string_view kRetryAfterUrl = "type.hivt/retry_after_ms";

int AgentsOf(const scene::SceneInput& input) { return static_cast<int>(input.agents.size()); }

// What an exception escaping the predictor becomes: an answer for the calls it concerns.
absl::Status InternalErrorFrom(absl::string_view stage, const std::exception_ptr& exception) {
  std::string what = "unknown exception";
  try {
    std::rethrow_exception(exception);
  } catch (const std::exception& e) {
    what = e.what();
  } catch (...) {
  }
  // An exception's text (c10 adds a C++ stack trace) can be long; the first line says what.
  what = what.substr(0, std::min(what.find('\n'), size_t{512}));
  return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                   absl::StrCat(stage, " failed: ", what));
}

// The distinct requests of some scenes, in first-seen order.
std::vector<uint64_t> RequestsOf(const std::vector<QueuedScene>& scenes) {
  std::vector<uint64_t> ids;
  std::set<uint64_t> seen;
  for (const QueuedScene& scene : scenes) {
    if (seen.insert(scene.request_id).second) ids.push_back(scene.request_id);
  }
  return ids;
}

}  // namespace

int64_t InputBytes(const scene::SceneInput& input) {
  auto bytes = static_cast<int64_t>(sizeof(scene::SceneInput) + input.scene_id.size() +
                                    input.hd_map_json.size() + input.hd_map_id.size() +
                                    input.hd_map_content_id.size());
  for (const scene::AgentInput& agent : input.agents) {
    bytes += static_cast<int64_t>(sizeof(scene::AgentInput) + agent.track_id.size() +
                                  agent.history.size() * sizeof(scene::AgentState));
  }
  return bytes;
}

std::optional<absl::Duration> RetryAfterOf(const absl::Status& status) {
  const auto payload = status.GetPayload(kRetryAfterUrl);  // absl::optional on Debian
  int64_t ms = 0;
  if (!payload || !absl::SimpleAtoi(std::string(*payload), &ms)) return std::nullopt;
  return absl::Milliseconds(ms);
}

DynamicBatcher::DynamicBatcher(Predictor& predictor, const BatcherOptions& options, Scheduler& cpu,
                               Scheduler& device, Clock& clock, BatchObserver& observer)
    : predictor_(predictor),
      options_(options),
      cpu_(cpu),
      device_(device),
      clock_(clock),
      observer_(observer),
      policy_(options) {}

DynamicBatcher::~DynamicBatcher() { RejectOutstanding(); }

void DynamicBatcher::RunDeferred(Deferred& deferred) {
  for (std::function<void()>& action : deferred) {
    // A `done` that throws must not take the scheduler thread, or the other answers, with it.
    try {
      action();
    } catch (...) {
    }
  }
  deferred.clear();
}

absl::Status DynamicBatcher::Admit(int scenes, int agents, int64_t bytes, absl::Time deadline,
                                   absl::Time now, LateWork late, bool* probe, Rejection* reason) {
  *reason = Rejection::kQueueFull;
  if (!accepting_) {
    *reason = Rejection::kShuttingDown;
    return MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                     "the server is draining; retry on another replica");
  }
  if (scenes > options_.max_queued_scenes || agents > options_.max_queued_agents ||
      bytes > options_.max_queued_bytes) {
    *reason = Rejection::kFailed;
    return MakeError(
        absl::StatusCode::kInvalidArgument, ErrorReason::kInvalidRequest,
        absl::StrCat("scenes: ", scenes, " scenes, ", agents, " agents and ", bytes >> 20,
                     " MiB exceed what the queue can ever hold (batching.max_queued_scenes ",
                     options_.max_queued_scenes, ", batching.max_queued_agents ",
                     options_.max_queued_agents, ", batching.max_queued_mb ",
                     options_.max_queued_bytes >> 20, "); send them in smaller requests"));
  }
  // The work due no later than this call's deadline runs before it (earliest deadline first).
  int ahead_scenes = 0;
  int ahead_agents = 0;
  for (const auto& [ticket, request] : requests_) {
    if (request.deadline <= deadline) {
      ahead_scenes += request.remaining;
      ahead_agents += request.remaining_agents;
    }
  }
  const absl::Duration done_in =
      policy_.EstimateCompletion(ahead_scenes, ahead_agents, scenes, agents);
  // A probe is dropped only once its deadline has passed: work that may run late, and the first
  // call after a long idle (whose estimate may be stale: the probe refreshes it).
  *probe = late == LateWork::kRun || (requests_.empty() && running_batches_ == 0 &&
                                      now - last_batch_end_ >= options_.stale_estimate_after);
  if (deadline <= now) {
    *reason = Rejection::kDeadlineExceeded;
    return MakeError(absl::StatusCode::kDeadlineExceeded, ErrorReason::kDeadlineExceeded,
                     "the deadline has passed");
  }
  if (deadline <= now + done_in && !*probe) {
    *reason = Rejection::kDeadlineExceeded;
    return MakeError(
        absl::StatusCode::kDeadlineExceeded, ErrorReason::kDeadlineExceeded,
        absl::StrCat("the deadline cannot be met: the answer would take about ",
                     absl::FormatDuration(absl::Trunc(done_in, absl::Milliseconds(1))),
                     " (this call's work and ", ahead_scenes, " scenes due before it), ",
                     absl::FormatDuration(absl::Trunc(deadline - now, absl::Milliseconds(1))),
                     " are left"));
  }
  if (!policy_.Reserve(scenes, agents, bytes)) {
    const absl::Duration retry_after = policy_.RetryAfter();
    absl::Status rejected = MakeError(
        absl::StatusCode::kResourceExhausted, ErrorReason::kQueueFull,
        absl::StrCat("the queue holds ", policy_.ReservedScenes(), " scenes, ",
                     policy_.ReservedAgents(), " agents and ", policy_.ReservedBytes() >> 20,
                     " MiB (batching.max_queued_scenes ", options_.max_queued_scenes,
                     ", batching.max_queued_agents ", options_.max_queued_agents,
                     ", batching.max_queued_mb ", options_.max_queued_bytes >> 20,
                     "); retry after ", absl::ToInt64Milliseconds(retry_after), " ms"));
    rejected.SetPayload(kRetryAfterUrl,
                        absl::Cord(absl::StrCat(absl::ToInt64Milliseconds(retry_after))));
    return rejected;
  }
  return absl::OkStatus();
}

DynamicBatcher::Ticket DynamicBatcher::Submit(std::vector<scene::SceneInput> scenes,
                                              absl::Time deadline, Done done, LateWork late) {
  if (scenes.empty()) {
    done(std::vector<scene::SceneForecast>());
    return kNoTicket;
  }
  int agents = 0;
  int64_t bytes = 0;
  for (const scene::SceneInput& input : scenes) {
    agents += AgentsOf(input);
    bytes += InputBytes(input);
  }
  absl::Status rejected;
  Rejection reason = Rejection::kQueueFull;
  {
    hivt::MutexLock lock(&mu_);
    bool probe = false;
    rejected = Admit(static_cast<int>(scenes.size()), agents, bytes, deadline, clock_.Now(), late,
                     &probe, &reason);
    if (rejected.ok()) {
      const Ticket ticket = next_ticket_++;
      auto inputs = std::make_shared<const std::vector<scene::SceneInput>>(std::move(scenes));
      if (requests_.empty()) ++busy_generation_;
      Request& request = requests_[ticket];
      request.inputs = inputs;
      request.forecasts.resize(inputs->size());
      request.remaining = static_cast<int>(inputs->size());
      request.remaining_agents = agents;
      request.deadline = deadline;
      request.probe = probe;
      request.done = std::move(done);
      for (int i = 0; i < static_cast<int>(inputs->size()); ++i) {
        cpu_.Schedule([this, ticket, i, inputs] { PrepareScene(ticket, i, inputs); });
      }
      return ticket;
    }
  }
  observer_.OnRejected(reason);
  done(std::move(rejected));
  return kNoTicket;
}

void DynamicBatcher::PrepareScene(
    Ticket ticket, int index, const std::shared_ptr<const std::vector<scene::SceneInput>>& inputs) {
  const scene::SceneInput& input = (*inputs)[index];
  absl::Time wall_deadline;
  bool probe = false;
  {
    hivt::MutexLock lock(&mu_);
    auto found = requests_.find(ticket);
    if (found == requests_.end()) {  // answered already: skip the work
      policy_.Unreserve(1, AgentsOf(input), InputBytes(input));
      return;
    }
    // The predictor waits on the wall clock; the request's deadline is on the batcher's.
    wall_deadline = absl::Now() + (found->second.deadline - clock_.Now());
    probe = found->second.probe;
  }
  absl::StatusOr<std::unique_ptr<PreparedScene>> prepared;
  try {
    prepared = predictor_.Prepare(input, wall_deadline);
  } catch (...) {
    prepared = InternalErrorFrom("preparing the scene", std::current_exception());
  }
  if (!prepared.ok())
    prepared = WithParentField(prepared.status(), absl::StrCat("scenes[", index, "]"));
  Deferred deferred;
  {
    hivt::MutexLock lock(&mu_);
    const absl::Time now = clock_.Now();
    auto found = requests_.find(ticket);
    if (found == requests_.end() || !prepared.ok()) {
      policy_.Unreserve(1, AgentsOf(input), InputBytes(input));
      if (found != requests_.end()) {
        Fail(ticket, prepared.status(), Rejection::kFailed, &deferred);
      }
    } else {
      QueuedScene queued;
      queued.request_id = ticket;
      queued.index = index;
      queued.cost = (*prepared)->Cost();
      queued.model_key = (*prepared)->ModelKey();
      queued.queued_agents = AgentsOf(input);
      queued.queued_bytes = InputBytes(input);
      queued.deadline = found->second.deadline;
      queued.probe = probe;
      queued.enqueued_at = now;
      queued.prepared = *std::move(prepared);
      policy_.Add(std::move(queued));
    }
    Pump(now, &deferred);
  }
  RunDeferred(deferred);
}

void DynamicBatcher::RunBatch(std::vector<QueuedScene> batch) {
  const absl::Time started = clock_.Now();
  std::vector<std::unique_ptr<PreparedScene>> prepared;
  prepared.reserve(batch.size());
  int agents = 0;
  for (QueuedScene& scene : batch) {
    const absl::Duration wait = started - scene.enqueued_at;
    observer_.OnQueueWait(wait);
    scene.prepared->timings.queue_s = absl::ToDoubleSeconds(wait);
    agents += scene.cost.agents;
    prepared.push_back(std::move(scene.prepared));
  }
  absl::StatusOr<std::vector<scene::SceneForecast>> result;
  try {
    result = predictor_.RunBatch(std::move(prepared));
  } catch (...) {
    result = InternalErrorFrom("the batch", std::current_exception());
  }
  const absl::Time finished = clock_.Now();
  observer_.OnBatch(static_cast<int>(batch.size()), agents, finished - started);
  if (result.ok() && result->size() != batch.size()) {
    result = MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                       absl::StrCat("RunBatch returned ", result->size(), " forecasts for ",
                                    batch.size(), " scenes"));
  }
  Deferred deferred;
  {
    hivt::MutexLock lock(&mu_);
    --running_batches_;
    policy_.ObserveBatch(agents, finished - started);
    last_batch_end_ = finished;
    if (!result.ok()) {
      for (uint64_t id : RequestsOf(batch))
        Fail(id, result.status(), Rejection::kFailed, &deferred);
    } else {
      for (size_t k = 0; k < batch.size(); ++k) {
        auto found = requests_.find(batch[k].request_id);
        if (found == requests_.end()) continue;  // cancelled or failed meanwhile
        Request& request = found->second;
        scene::SceneForecast& forecast = request.forecasts[batch[k].index];
        forecast = std::move((*result)[k]);
        forecast.timings.queue_s = absl::ToDoubleSeconds(started - batch[k].enqueued_at);
        // A predictor that does not time its stages reports the whole batch as model time.
        if (forecast.timings.model_s == 0.0 && forecast.timings.postprocess_s == 0.0) {
          forecast.timings.model_s = absl::ToDoubleSeconds(finished - started);
        }
        request.remaining_agents -= batch[k].queued_agents;
        if (--request.remaining == 0) {
          deferred.push_back(
              [done = std::move(request.done), forecasts = std::move(request.forecasts)]() mutable {
                done(std::move(forecasts));
              });
          requests_.erase(found);
          NoteIdle(finished);
        }
      }
    }
    Pump(finished, &deferred);
  }
  // The answers (protobuf and frame conversion in the service) are built on the CPU pool, so
  // that the device thread is free for the next batch at once.
  if (!deferred.empty()) {
    auto answers = std::make_shared<Deferred>(std::move(deferred));
    cpu_.Schedule([answers] { RunDeferred(*answers); });
  }
}

void DynamicBatcher::OnTimer(const std::shared_ptr<Scheduler::TaskId>& id) {
  Deferred deferred;
  {
    hivt::MutexLock lock(&mu_);
    if (timer_id_ == *id) timer_id_.reset();
    Pump(clock_.Now(), &deferred);
  }
  RunDeferred(deferred);
}

void DynamicBatcher::Pump(absl::Time now, Deferred* deferred) {
  std::vector<QueuedScene> expired = policy_.TakeExpired(now);
  for (const QueuedScene& scene : expired) {
    const absl::Duration alone = policy_.Cost().Estimate(1, scene.cost.agents);
    Fail(scene.request_id,
         MakeError(
             absl::StatusCode::kDeadlineExceeded, ErrorReason::kDeadlineExceeded,
             absl::StrCat("the deadline would pass before the model ran (scenes[", scene.index,
                          "] alone takes about ",
                          absl::FormatDuration(absl::Trunc(alone, absl::Microseconds(100))), ")")),
         Rejection::kDeadlineExceeded, deferred);
  }
  while (running_batches_ < options_.workers) {
    std::optional<std::vector<QueuedScene>> batch = policy_.TakeBatch(now);
    if (!batch) break;
    ++running_batches_;
    // std::function needs a copyable closure; the batch moves through a shared_ptr.
    auto shared = std::make_shared<std::vector<QueuedScene>>(*std::move(batch));
    device_.Schedule([this, shared] { RunBatch(std::move(*shared)); });
  }
  observer_.OnQueueDepth(policy_.QueuedScenes(), policy_.QueuedAgents());
  const std::optional<absl::Time> next = policy_.NextDecisionTime(now);
  if (!next || (timer_id_ && timer_at_ <= *next)) return;
  CancelTimer();
  timer_at_ = *next;
  // The id is only known once ScheduleAt returns; OnTimer reads it under mu_, held here.
  auto id_holder = std::make_shared<Scheduler::TaskId>(0);
  const Scheduler::TaskId id = cpu_.ScheduleAt(*next, [this, id_holder] { OnTimer(id_holder); });
  *id_holder = id;
  timer_id_ = id;
}

void DynamicBatcher::CancelTimer() {
  if (!timer_id_) return;
  cpu_.Cancel(*timer_id_);  // when it already started, OnTimer just pumps once more
  timer_id_.reset();
}

void DynamicBatcher::Fail(Ticket ticket, const absl::Status& status, Rejection reason,
                          Deferred* deferred) {
  auto found = requests_.find(ticket);
  if (found == requests_.end()) return;
  policy_.TakeRequest(ticket);  // returns their room; the scenes are dropped
  observer_.OnRejected(reason);
  deferred->push_back([done = std::move(found->second.done), status] { done(status); });
  requests_.erase(found);
  NoteIdle(clock_.Now());
}

void DynamicBatcher::NoteIdle(absl::Time now) {
  if (!requests_.empty() || idle_check_armed_ || !accepting_) return;
  idle_check_armed_ = true;
  const uint64_t generation = busy_generation_;
  cpu_.ScheduleAt(now + options_.release_memory_after_idle,
                  [this, generation] { OnIdleCheck(generation); });
}

void DynamicBatcher::OnIdleCheck(uint64_t generation) {
  {
    hivt::MutexLock lock(&mu_);
    idle_check_armed_ = false;
    if (generation != busy_generation_ || !requests_.empty()) {
      // Busy again meanwhile: check again once that burst is over.
      NoteIdle(clock_.Now());
      return;
    }
  }
  ReleaseFreedHeapMemory();
  observer_.OnIdle();
}

void DynamicBatcher::Cancel(Ticket ticket) {
  if (ticket == kNoTicket) return;
  Deferred deferred;
  {
    hivt::MutexLock lock(&mu_);
    Fail(ticket, absl::CancelledError("the client cancelled the request"), Rejection::kCancelled,
         &deferred);
    Pump(clock_.Now(), &deferred);
  }
  RunDeferred(deferred);
}

void DynamicBatcher::BeginDrain() {
  Deferred deferred;
  {
    hivt::MutexLock lock(&mu_);
    accepting_ = false;
    policy_.SetFlushing(true);
    Pump(clock_.Now(), &deferred);
  }
  RunDeferred(deferred);
}

void DynamicBatcher::RejectOutstanding() {
  Deferred deferred;
  {
    hivt::MutexLock lock(&mu_);
    accepting_ = false;
    std::vector<Ticket> tickets;
    tickets.reserve(requests_.size());
    for (const auto& [ticket, request] : requests_) tickets.push_back(ticket);
    std::sort(tickets.begin(), tickets.end());
    for (Ticket ticket : tickets) {
      Fail(ticket,
           MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                     "the server stopped before this request was answered; retry on another "
                     "replica"),
           Rejection::kShuttingDown, &deferred);
    }
    CancelTimer();
  }
  RunDeferred(deferred);
}

void DynamicBatcher::Drain(absl::Time deadline) {
  BeginDrain();
  {
    hivt::MutexLock lock(&mu_);
    mu_.AwaitWithDeadline([this]() ABSL_NO_THREAD_SAFETY_ANALYSIS { return requests_.empty(); },
                          deadline);
  }
  RejectOutstanding();
}

int DynamicBatcher::OutstandingRequests() const {
  hivt::MutexLock lock(&mu_);
  return static_cast<int>(requests_.size());
}

}  // namespace hivt::serving
