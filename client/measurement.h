// What hivt-client's load generators (bench, replay) compute from what they measured: latency
// percentiles, and the window a throughput divides by.
#pragma once

#include <chrono>
#include <cstdint>
#include <vector>

namespace hivt::client {

struct LatencyStats {
  int64_t count = 0;
  double mean = 0.0;
  double p50 = 0.0;
  double p90 = 0.0;
  double p99 = 0.0;
  double p999 = 0.0;
  double max = 0.0;
};

// Nearest-rank percentiles: pQ is the smallest value with at least Q % of the values at or below
// it, so a p99 of 100 values is the 99th smallest, never an interpolation between two. All zero
// for no values.
LatencyStats SummarizeLatencies(std::vector<double> values);

// The seconds a throughput divides by: from the start of measuring to the end of the run, the
// later of the scheduled end and the last answer. Ending at the last answer alone would leave out
// the scheduled time in which nothing more was answered, and read high.
double MeasuringWindowSeconds(std::chrono::steady_clock::time_point measure_from,
                              std::chrono::steady_clock::time_point scheduled_end,
                              std::chrono::steady_clock::time_point last_answer);

}  // namespace hivt::client
