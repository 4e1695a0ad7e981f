// Scheduler: where the batcher's work runs. The batcher never starts a thread; it hands tasks to
// a Scheduler. ThreadPoolScheduler runs them on a fixed pool; tests use ManualScheduler
// (tests/support/manual_scheduler.h), which runs them when the test says.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

#include <absl/time/time.h>

#include "common/mutex.h"

namespace hivt::serving {

// Implementations are thread-safe.
class Scheduler {
 public:
  using Task = std::function<void()>;
  using TaskId = uint64_t;

  virtual ~Scheduler() = default;
  // Runs `task` once, soon, on a thread of the scheduler's choosing.
  virtual void Schedule(Task task) = 0;
  // Runs `task` once, at or after `when` (as the scheduler's clock reads it).
  virtual TaskId ScheduleAt(absl::Time when, Task task) = 0;
  // Removes a task of ScheduleAt that has not started; true when it was removed (and will
  // never run), false when it already ran, is running, or was never scheduled.
  virtual bool Cancel(TaskId id) = 0;
};

// A fixed pool of threads on the wall clock; timers are served by whichever thread is free.
// An exception a task throws is logged and ends only that task. Thread-safe. Stop() (also run by
// the destructor) drops the timers that are not yet due, runs the tasks already queued, and joins
// the threads.
class ThreadPoolScheduler final : public Scheduler {
 public:
  ThreadPoolScheduler(std::string name, int threads);
  ThreadPoolScheduler(const ThreadPoolScheduler&) = delete;
  ThreadPoolScheduler& operator=(const ThreadPoolScheduler&) = delete;
  ~ThreadPoolScheduler() override;

  void Schedule(Task task) override;
  TaskId ScheduleAt(absl::Time when, Task task) override;
  bool Cancel(TaskId id) override;
  void Stop();

 private:
  using TimerMap = std::multimap<absl::Time, std::pair<TaskId, Task>>;
  void WorkerLoop();
  void RunGuarded(Task& task);

  const std::string name_;
  hivt::Mutex mu_;  // Guards the queues and the flag; never held while a task runs.
  std::vector<Task> ready_ ABSL_GUARDED_BY(mu_);  // FIFO: served from ready_head_
  size_t ready_head_ ABSL_GUARDED_BY(mu_) = 0;
  TimerMap timers_ ABSL_GUARDED_BY(mu_);
  std::unordered_map<TaskId, TimerMap::iterator> timer_index_ ABSL_GUARDED_BY(mu_);
  TaskId next_id_ ABSL_GUARDED_BY(mu_) = 1;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
  bool joined_ = false;  // only touched by Stop's caller
};

}  // namespace hivt::serving
