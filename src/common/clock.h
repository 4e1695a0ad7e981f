// Clock: the one way code that makes time-based decisions reads the time, so that tests can
// substitute tests/support/fake_clock.h. RealClock reads absl::Now().
#pragma once

#include <absl/time/time.h>

namespace hivt {

// Implementations are thread-safe.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual absl::Time Now() = 0;
};

// The wall clock. Stateless, thread-safe.
class RealClock final : public Clock {
 public:
  absl::Time Now() override;
};

}  // namespace hivt
