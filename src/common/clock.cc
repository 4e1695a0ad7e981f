#include "common/clock.h"

#include <absl/time/clock.h>

namespace hivt {

absl::Time RealClock::Now() { return absl::Now(); }

}  // namespace hivt
