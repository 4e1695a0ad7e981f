#include "serving/scheduler.h"

#include <exception>

#include <absl/time/clock.h>
#include <spdlog/spdlog.h>

namespace hivt::serving {

ThreadPoolScheduler::ThreadPoolScheduler(std::string name, int threads) : name_(std::move(name)) {
  threads_.reserve(threads);
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { WorkerLoop(); });
}

ThreadPoolScheduler::~ThreadPoolScheduler() { Stop(); }

void ThreadPoolScheduler::Schedule(Task task) {
  hivt::MutexLock lock(&mu_);
  if (stopping_) return;
  ready_.push_back(std::move(task));
}

Scheduler::TaskId ThreadPoolScheduler::ScheduleAt(absl::Time when, Task task) {
  hivt::MutexLock lock(&mu_);
  const TaskId id = next_id_++;
  if (stopping_) return id;
  timer_index_[id] = timers_.emplace(when, std::make_pair(id, std::move(task)));
  return id;
}

bool ThreadPoolScheduler::Cancel(TaskId id) {
  hivt::MutexLock lock(&mu_);
  auto found = timer_index_.find(id);
  if (found == timer_index_.end()) return false;
  timers_.erase(found->second);
  timer_index_.erase(found);
  return true;
}

void ThreadPoolScheduler::WorkerLoop() {
  for (;;) {
    Task task;
    {
      hivt::MutexLock lock(&mu_);
      for (;;) {
        if (ready_head_ < ready_.size()) {
          task = std::move(ready_[ready_head_++]);
          if (ready_head_ == ready_.size()) {
            ready_.clear();
            ready_head_ = 0;
          }
          break;
        }
        const absl::Time now = absl::Now();
        if (!timers_.empty() && timers_.begin()->first <= now) {
          auto first = timers_.begin();
          task = std::move(first->second.second);
          timer_index_.erase(first->second.first);
          timers_.erase(first);
          break;
        }
        if (stopping_) return;
        // Woken by a new task, an earlier timer or Stop (each changes guarded state), or at the
        // first timer's time.
        const absl::Time wake = timers_.empty() ? absl::InfiniteFuture() : timers_.begin()->first;
        mu_.AwaitWithDeadline(
            [this, wake]() ABSL_NO_THREAD_SAFETY_ANALYSIS {
              // Runs under mu_ (the Await contract); the analysis cannot see into the lambda.
              return ready_head_ < ready_.size() || stopping_ ||
                     (!timers_.empty() && timers_.begin()->first < wake);
            },
            wake);
      }
    }
    RunGuarded(task);
  }
}

void ThreadPoolScheduler::RunGuarded(Task& task) {
  // The last barrier: callers answer their own calls on failure (DynamicBatcher does), so what
  // arrives here is a bug; it is logged, and the thread serves the next task instead of ending
  // the process through std::terminate.
  try {
    task();
  } catch (const std::exception& e) {
    spdlog::error("task_failed pool={} what={}", name_, e.what());
  } catch (...) {
    spdlog::error("task_failed pool={} what=unknown exception", name_);
  }
}

void ThreadPoolScheduler::Stop() {
  if (joined_) return;
  {
    hivt::MutexLock lock(&mu_);
    stopping_ = true;
    timers_.clear();
    timer_index_.clear();
  }
  for (std::thread& thread : threads_) thread.join();
  joined_ = true;
}

}  // namespace hivt::serving
