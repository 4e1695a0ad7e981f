#include "serving/request_executor.h"

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"

namespace hivt::serving {

absl::Status ExecutorOptions::Validate() const {
  if (worker_threads < 1) {
    return absl::InvalidArgumentError("executor.worker_threads: must be at least 1");
  }
  if (max_queued_requests < 1) {
    return absl::InvalidArgumentError("executor.max_queued_requests: must be at least 1");
  }
  return absl::OkStatus();
}

RequestExecutor::RequestExecutor(Predictor& predictor, const ExecutorOptions& options)
    : predictor_(predictor), options_(options) {
  workers_.reserve(options_.worker_threads);
  for (int i = 0; i < options_.worker_threads; ++i) workers_.emplace_back([this] { WorkerLoop(); });
}

RequestExecutor::~RequestExecutor() { Drain(absl::Now()); }

void RequestExecutor::Submit(std::vector<scene::SceneInput> scenes, absl::Time deadline,
                             Done done) {
  bool draining = false;
  {
    absl::MutexLock lock(&mu_);
    draining = !accepting_;
    if (!draining && static_cast<int>(queue_.size()) < options_.max_queued_requests) {
      queue_.push_back(Job{std::move(scenes), deadline, absl::Now(), std::move(done)});
      return;
    }
  }
  if (draining) {
    done(MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                   "the server is draining; retry on another replica"));
    return;
  }
  done(MakeError(absl::StatusCode::kResourceExhausted, ErrorReason::kQueueFull,
                 absl::StrCat("more than ", options_.max_queued_requests,
                              " requests queued (executor.max_queued_requests)")));
}

void RequestExecutor::WorkerLoop() {
  for (;;) {
    Job job;
    {
      absl::MutexLock lock(&mu_);
      mu_.Await(absl::Condition(
          +[](RequestExecutor* self) ABSL_EXCLUSIVE_LOCKS_REQUIRED(self->mu_) {
            return !self->queue_.empty() || self->stopping_;
          },
          this));
      if (queue_.empty()) return;  // stopping and nothing left
      job = std::move(queue_.front());
      queue_.pop_front();
    }
    const absl::Time started = absl::Now();
    if (started > job.deadline) {
      job.done(MakeError(absl::StatusCode::kDeadlineExceeded, ErrorReason::kDeadlineExceeded,
                         "the deadline passed while the request was queued"));
      continue;
    }
    absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor_.Predict(job.scenes);
    if (result.ok()) {
      const double queue_s = absl::ToDoubleSeconds(started - job.enqueued_at);
      for (scene::SceneForecast& forecast : *result) forecast.timings.queue_s = queue_s;
    }
    job.done(std::move(result));
  }
}

void RequestExecutor::Drain(absl::Time deadline) {
  std::deque<Job> abandoned;
  {
    absl::MutexLock lock(&mu_);
    if (stopping_) return;
    accepting_ = false;
    mu_.AwaitWithDeadline(absl::Condition(
                              +[](std::deque<Job>* queue) { return queue->empty(); }, &queue_),
                          deadline);
    abandoned.swap(queue_);
    stopping_ = true;
  }
  for (Job& job : abandoned) {
    job.done(MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                       "the server stopped before this request ran; retry on another replica"));
  }
  for (std::thread& worker : workers_) worker.join();
}

}  // namespace hivt::serving
