// The load generators' arithmetic: nearest-rank latency percentiles and the window a throughput
// divides by.
#include "measurement.h"

#include <chrono>
#include <vector>

#include <gtest/gtest.h>

namespace hivt::client {
namespace {

using std::chrono::milliseconds;
using std::chrono::seconds;

std::vector<double> OneTo(int n) {
  std::vector<double> values;
  for (int i = n; i >= 1; --i) values.push_back(i);  // unsorted on purpose
  return values;
}

TEST(MeasurementTest, PercentilesAreNearestRankValuesOfTheSample) {
  const LatencyStats hundred = SummarizeLatencies(OneTo(100));
  EXPECT_EQ(hundred.count, 100);
  EXPECT_DOUBLE_EQ(hundred.p50, 50.0);
  EXPECT_DOUBLE_EQ(hundred.p90, 90.0);
  EXPECT_DOUBLE_EQ(hundred.p99, 99.0);
  EXPECT_DOUBLE_EQ(hundred.p999, 100.0);
  EXPECT_DOUBLE_EQ(hundred.max, 100.0);
  EXPECT_DOUBLE_EQ(hundred.mean, 50.5);

  const LatencyStats ten = SummarizeLatencies(OneTo(10));
  EXPECT_DOUBLE_EQ(ten.p50, 5.0);
  EXPECT_DOUBLE_EQ(ten.p90, 9.0);
  EXPECT_DOUBLE_EQ(ten.p99, 10.0);
}

TEST(MeasurementTest, OneValueIsEveryPercentileAndNoValuesAreAllZero) {
  const LatencyStats one = SummarizeLatencies({7.5});
  EXPECT_DOUBLE_EQ(one.p50, 7.5);
  EXPECT_DOUBLE_EQ(one.p99, 7.5);
  EXPECT_DOUBLE_EQ(one.max, 7.5);
  const LatencyStats none = SummarizeLatencies({});
  EXPECT_EQ(none.count, 0);
  EXPECT_DOUBLE_EQ(none.p50, 0.0);
  EXPECT_DOUBLE_EQ(none.max, 0.0);
  EXPECT_DOUBLE_EQ(none.mean, 0.0);
}

TEST(MeasurementTest, TheWindowRunsToTheScheduledEndWhenTheLastAnswerCameBefore) {
  const auto from = std::chrono::steady_clock::time_point(seconds(100));
  EXPECT_DOUBLE_EQ(MeasuringWindowSeconds(from, from + seconds(15), from + milliseconds(12480)),
                   15.0);
}

TEST(MeasurementTest, TheWindowRunsToTheLastAnswerWhenItCameAfterTheScheduledEnd) {
  const auto from = std::chrono::steady_clock::time_point(seconds(100));
  EXPECT_DOUBLE_EQ(MeasuringWindowSeconds(from, from + seconds(15), from + milliseconds(16250)),
                   16.25);
}

TEST(MeasurementTest, TheWindowIsTheScheduleWithoutAnyAnswer) {
  const auto from = std::chrono::steady_clock::time_point(seconds(100));
  EXPECT_DOUBLE_EQ(MeasuringWindowSeconds(from, from + seconds(10),
                                          std::chrono::steady_clock::time_point::min()),
                   10.0);
}

}  // namespace
}  // namespace hivt::client
