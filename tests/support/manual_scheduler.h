// ManualScheduler: a Scheduler that runs nothing until the test calls RunReady(), on the test's
// thread; timers fire once the FakeClock has been advanced past them. Thread-safe.
#pragma once

#include <functional>
#include <map>
#include <utility>
#include <vector>

#include "common/mutex.h"
#include "serving/scheduler.h"
#include "support/fake_clock.h"

namespace hivt::testing {

class ManualScheduler final : public serving::Scheduler {
 public:
  explicit ManualScheduler(FakeClock& clock) : clock_(clock) {}

  void Schedule(Task task) override {
    hivt::MutexLock lock(&mu_);
    ready_.push_back(std::move(task));
  }
  TaskId ScheduleAt(absl::Time when, Task task) override {
    hivt::MutexLock lock(&mu_);
    const TaskId id = next_id_++;
    timers_.emplace(id, std::make_pair(when, std::move(task)));
    return id;
  }
  bool Cancel(TaskId id) override {
    hivt::MutexLock lock(&mu_);
    return timers_.erase(id) > 0;
  }

  // Runs ready tasks (in order, including those they schedule) and due timers until none is
  // left; returns how many ran.
  int RunReady() {
    int ran = 0;
    while (std::function<void()> task = Next()) {
      task();
      ++ran;
    }
    return ran;
  }

  int ReadyTasks() {
    hivt::MutexLock lock(&mu_);
    return static_cast<int>(ready_.size());
  }
  int PendingTimers() {
    hivt::MutexLock lock(&mu_);
    return static_cast<int>(timers_.size());
  }

 private:
  std::function<void()> Next() {
    const absl::Time now = clock_.Now();
    hivt::MutexLock lock(&mu_);
    if (!ready_.empty()) {
      std::function<void()> task = std::move(ready_.front());
      ready_.erase(ready_.begin());
      return task;
    }
    auto due = timers_.end();
    for (auto it = timers_.begin(); it != timers_.end(); ++it) {
      if (it->second.first <= now &&
          (due == timers_.end() || it->second.first < due->second.first)) {
        due = it;
      }
    }
    if (due == timers_.end()) return nullptr;
    std::function<void()> task = std::move(due->second.second);
    timers_.erase(due);
    return task;
  }

  FakeClock& clock_;
  hivt::Mutex mu_;  // Guards the queues; never held while a task runs.
  std::vector<Task> ready_ ABSL_GUARDED_BY(mu_);
  std::map<TaskId, std::pair<absl::Time, Task>> timers_ ABSL_GUARDED_BY(mu_);
  TaskId next_id_ ABSL_GUARDED_BY(mu_) = 1;
};

}  // namespace hivt::testing
