// RequestExecutor: a bounded queue of validated requests in front of a Predictor, served by a
// fixed pool of worker threads. Expired work is answered DEADLINE_EXCEEDED before it runs; on
// Drain the queue is finished within the drain time and whatever remains is answered
// UNAVAILABLE, so no accepted request is ever dropped silently.
#pragma once

#include <deque>
#include <functional>
#include <thread>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/synchronization/mutex.h>
#include <absl/time/time.h>

#include "scene/scene_input.h"
#include "serving/predictor.h"

namespace hivt::serving {

struct ExecutorOptions {
  int worker_threads = 2;         // one per core on the 2-core reference machine
  int max_queued_requests = 256;  // beyond this Submit answers RESOURCE_EXHAUSTED at once
  absl::Status Validate() const;
};

// Thread-safe.
class RequestExecutor {
 public:
  using Done = std::function<void(absl::StatusOr<std::vector<scene::SceneForecast>>)>;

  RequestExecutor(Predictor& predictor, const ExecutorOptions& options);
  RequestExecutor(const RequestExecutor&) = delete;
  RequestExecutor& operator=(const RequestExecutor&) = delete;
  ~RequestExecutor();  // Drain(now) if Drain was not called

  // `done` runs exactly once: on a worker thread, or inline when the work is rejected.
  void Submit(std::vector<scene::SceneInput> scenes, absl::Time deadline, Done done);

  // Stops accepting work, lets the workers finish the queue until `deadline`, then answers
  // what is still queued with UNAVAILABLE and joins the workers. Idempotent.
  void Drain(absl::Time deadline);

 private:
  struct Job {
    std::vector<scene::SceneInput> scenes;
    absl::Time deadline;
    absl::Time enqueued_at;
    Done done;
  };
  void WorkerLoop();

  Predictor& predictor_;
  const ExecutorOptions options_;
  absl::Mutex mu_;  // Guards the queue and the flags; never held while predicting.
  std::deque<Job> queue_ ABSL_GUARDED_BY(mu_);
  bool accepting_ ABSL_GUARDED_BY(mu_) = true;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> workers_;
};

}  // namespace hivt::serving
