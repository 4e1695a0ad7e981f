#include "measurement.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace hivt::client {

LatencyStats SummarizeLatencies(std::vector<double> values) {
  LatencyStats stats;
  if (values.empty()) return stats;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  const auto rank = [&](double q) {
    const auto at_least = static_cast<size_t>(std::ceil(q * static_cast<double>(n) - 1e-9));
    return values[std::clamp<size_t>(at_least, 1, n) - 1];
  };
  stats.count = static_cast<int64_t>(n);
  stats.mean = std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(n);
  stats.p50 = rank(0.50);
  stats.p90 = rank(0.90);
  stats.p99 = rank(0.99);
  stats.p999 = rank(0.999);
  stats.max = values.back();
  return stats;
}

double MeasuringWindowSeconds(std::chrono::steady_clock::time_point measure_from,
                              std::chrono::steady_clock::time_point scheduled_end,
                              std::chrono::steady_clock::time_point last_answer) {
  return std::chrono::duration<double>(std::max(scheduled_end, last_answer) - measure_from).count();
}

}  // namespace hivt::client
