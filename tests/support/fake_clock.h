// FakeClock: a Clock that moves only when a test calls Advance(). Thread-safe.
#pragma once

#include <absl/time/time.h>

#include "common/clock.h"
#include "common/mutex.h"

namespace hivt::testing {

class FakeClock final : public Clock {
 public:
  explicit FakeClock(absl::Time start = absl::FromUnixSeconds(1'700'000'000)) : now_(start) {}
  absl::Time Now() override {
    hivt::MutexLock lock(&mu_);
    return now_;
  }
  void Advance(absl::Duration duration) {
    hivt::MutexLock lock(&mu_);
    now_ += duration;
  }

 private:
  hivt::Mutex mu_;  // Guards now_.
  absl::Time now_ ABSL_GUARDED_BY(mu_);
};

}  // namespace hivt::testing
