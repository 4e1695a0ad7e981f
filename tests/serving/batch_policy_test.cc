#include "serving/batch_policy.h"

#include <gtest/gtest.h>

namespace hivt::serving {
namespace {

const absl::Time kStart = absl::FromUnixSeconds(1'000'000);
const absl::Duration kMs = absl::Milliseconds(1);

BatcherOptions OptionsWith(int max_batch_scenes, absl::Duration max_batch_delay) {
  BatcherOptions options;
  options.max_batch_scenes = max_batch_scenes;
  options.max_batch_delay = max_batch_delay;
  return options;
}

QueuedScene MakeQueuedScene(absl::Time enqueued_at, absl::Time deadline = absl::InfiniteFuture(),
                            uint64_t request_id = 1, int agents = 1, int lanes = 0) {
  QueuedScene scene;
  scene.request_id = request_id;
  scene.cost = {agents, lanes};
  scene.queued_agents = agents;
  scene.deadline = deadline;
  scene.enqueued_at = enqueued_at;
  return scene;
}

// Reserves, then adds, as the batcher does.
void Enqueue(BatchPolicy& policy, QueuedScene scene) {
  ASSERT_TRUE(policy.Reserve(1, scene.queued_agents));
  policy.Add(std::move(scene));
}

TEST(BatchPolicyTest, CutsPartialBatchOnceOldestSceneHasWaitedMaxDelay) {
  BatchPolicy policy(OptionsWith(/*max_batch_scenes=*/8, /*max_batch_delay=*/5 * kMs));
  Enqueue(policy, MakeQueuedScene(/*enqueued_at=*/kStart));
  EXPECT_FALSE(policy.TakeBatch(kStart + 4 * kMs).has_value());
  EXPECT_EQ(policy.NextDecisionTime(kStart + 4 * kMs), kStart + 5 * kMs);
  EXPECT_EQ(policy.TakeBatch(kStart + 5 * kMs)->size(), 1u);
  EXPECT_EQ(policy.QueuedScenes(), 0);
  EXPECT_EQ(policy.ReservedScenes(), 0) << "a taken scene returns its room";
}

TEST(BatchPolicyTest, CutsAFullBatchAtOnceAndLeavesTheRest) {
  BatchPolicy policy(OptionsWith(/*max_batch_scenes=*/2, /*max_batch_delay=*/absl::Seconds(1)));
  for (int i = 0; i < 3; ++i) Enqueue(policy, MakeQueuedScene(kStart));
  EXPECT_EQ(policy.TakeBatch(kStart)->size(), 2u);
  EXPECT_FALSE(policy.TakeBatch(kStart).has_value()) << "one scene left, not full, not waited";
  EXPECT_EQ(policy.QueuedScenes(), 1);
}

TEST(BatchPolicyTest, CutsBeforeTheAgentOrLaneLimitIsExceeded) {
  BatcherOptions options = OptionsWith(16, absl::Seconds(1));
  options.max_batch_agents = 10;
  options.max_batch_lane_segments = 100;
  BatchPolicy policy(options);
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), 1, /*agents=*/6, /*lanes=*/10));
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), 1, /*agents=*/6, /*lanes=*/10));
  EXPECT_EQ(policy.TakeBatch(kStart)->size(), 1u) << "6 + 6 agents exceed 10";
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), 1, /*agents=*/1, /*lanes=*/95));
  EXPECT_EQ(policy.TakeBatch(kStart)->size(), 1u) << "10 + 95 lane segments exceed 100";
  EXPECT_FALSE(policy.TakeBatch(kStart).has_value());
}

TEST(BatchPolicyTest, RunsASceneLargerThanTheLimitAlone) {
  BatcherOptions options = OptionsWith(16, absl::Seconds(1));
  options.max_batch_agents = 10;
  BatchPolicy policy(options);
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), 1, /*agents=*/50));
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), 1, /*agents=*/1));
  std::optional<std::vector<QueuedScene>> batch = policy.TakeBatch(kStart);
  ASSERT_TRUE(batch.has_value());
  ASSERT_EQ(batch->size(), 1u);
  EXPECT_EQ((*batch)[0].cost.agents, 50);
}

TEST(BatchPolicyTest, OrdersScenesByEarliestDeadlineThenArrival) {
  BatchPolicy policy(OptionsWith(/*max_batch_scenes=*/3, absl::Seconds(1)));
  Enqueue(policy, MakeQueuedScene(kStart, kStart + absl::Seconds(30), /*request_id=*/1));
  Enqueue(policy, MakeQueuedScene(kStart, kStart + absl::Seconds(10), /*request_id=*/2));
  Enqueue(policy, MakeQueuedScene(kStart, kStart + absl::Seconds(20), /*request_id=*/3));
  Enqueue(policy, MakeQueuedScene(kStart, kStart + absl::Seconds(10), /*request_id=*/4));
  std::optional<std::vector<QueuedScene>> batch = policy.TakeBatch(kStart);
  ASSERT_TRUE(batch.has_value());
  std::vector<uint64_t> order;
  for (const QueuedScene& scene : *batch) order.push_back(scene.request_id);
  EXPECT_EQ(order, (std::vector<uint64_t>{2, 4, 3})) << "the 30 s deadline waits";
}

TEST(BatchPolicyTest, DropsScenesWhoseDeadlinePassedOrCannotBeMet) {
  BatchPolicy policy(OptionsWith(16, absl::Seconds(1)));
  policy.ObserveBatchTime(10 * kMs);
  Enqueue(policy, MakeQueuedScene(kStart, kStart - kMs, /*request_id=*/1));       // passed
  Enqueue(policy, MakeQueuedScene(kStart, kStart + 5 * kMs, /*request_id=*/2));   // < one batch
  Enqueue(policy, MakeQueuedScene(kStart, kStart + 50 * kMs, /*request_id=*/3));  // fine
  std::vector<QueuedScene> expired = policy.TakeExpired(kStart);
  ASSERT_EQ(expired.size(), 2u);
  EXPECT_EQ(expired[0].request_id, 1u);
  EXPECT_EQ(expired[1].request_id, 2u);
  EXPECT_EQ(policy.QueuedScenes(), 1);
  EXPECT_EQ(policy.ReservedScenes(), 1);
}

TEST(BatchPolicyTest, CutsEarlyWhenWaitingWouldMissTheEarliestDeadline) {
  BatchPolicy policy(OptionsWith(16, /*max_batch_delay=*/5 * kMs));
  policy.ObserveBatchTime(10 * kMs);
  Enqueue(policy, MakeQueuedScene(kStart, kStart + 20 * kMs));
  EXPECT_FALSE(policy.TakeBatch(kStart).has_value()) << "slack 10 ms > 5 ms delay";
  EXPECT_EQ(policy.NextDecisionTime(kStart), kStart + 5 * kMs)
      << "the max-delay and the urgency points coincide";
  EXPECT_TRUE(policy.TakeBatch(kStart + 5 * kMs).has_value());
}

TEST(BatchPolicyTest, NextDecisionTimeIncludesTheDropPointWhenTheCutPointHasPassed) {
  BatchPolicy policy(OptionsWith(16, /*max_batch_delay=*/5 * kMs));
  policy.ObserveBatchTime(10 * kMs);
  Enqueue(policy, MakeQueuedScene(kStart, kStart + 100 * kMs));
  // At +6 ms the batch is ready (workers may be busy); the next change is the drop point.
  EXPECT_EQ(policy.NextDecisionTime(kStart + 6 * kMs), kStart + 85 * kMs);
  EXPECT_EQ(policy.NextDecisionTime(kStart + 86 * kMs), kStart + 90 * kMs);
  EXPECT_FALSE(BatchPolicy(OptionsWith(1, kMs)).NextDecisionTime(kStart).has_value());
}

TEST(BatchPolicyTest, FlushingMakesEveryQueuedSceneReady) {
  BatchPolicy policy(OptionsWith(16, absl::Seconds(1)));
  Enqueue(policy, MakeQueuedScene(kStart));
  EXPECT_FALSE(policy.TakeBatch(kStart).has_value());
  policy.SetFlushing(true);
  EXPECT_EQ(policy.TakeBatch(kStart)->size(), 1u);
}

TEST(BatchPolicyTest, TakeRequestRemovesOnlyThatRequestsScenes) {
  BatchPolicy policy(OptionsWith(16, absl::Seconds(1)));
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), /*request_id=*/1));
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), /*request_id=*/2));
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), /*request_id=*/1));
  EXPECT_EQ(policy.TakeRequest(1).size(), 2u);
  EXPECT_EQ(policy.QueuedScenes(), 1);
  EXPECT_TRUE(policy.TakeRequest(7).empty());
}

TEST(BatchPolicyTest, ReserveRefusesBeyondTheSceneOrAgentBound) {
  BatcherOptions options;
  options.max_queued_scenes = 4;
  options.max_queued_agents = 100;
  BatchPolicy policy(options);
  EXPECT_TRUE(policy.Reserve(3, 30));
  EXPECT_FALSE(policy.Reserve(2, 2)) << "5 scenes > 4";
  EXPECT_FALSE(policy.Reserve(1, 71)) << "101 agents > 100";
  EXPECT_EQ(policy.ReservedScenes(), 3) << "a refused request reserves nothing";
  EXPECT_TRUE(policy.Reserve(1, 70));
  policy.Unreserve(4, 100);
  EXPECT_TRUE(policy.Reserve(4, 100));
}

TEST(BatchPolicyTest, RetryAfterGrowsWithTheQueueAndTheBatchTime) {
  BatcherOptions options = OptionsWith(/*max_batch_scenes=*/4, /*max_batch_delay=*/2 * kMs);
  BatchPolicy policy(options);
  EXPECT_EQ(policy.RetryAfter(), 2 * kMs) << "no estimate yet: the batch delay";
  policy.ObserveBatchTime(10 * kMs);
  ASSERT_TRUE(policy.Reserve(8, 8));
  EXPECT_EQ(policy.RetryAfter(), 22 * kMs) << "two batches of 10 ms ahead plus the delay";
}

TEST(BatchPolicyTest, BatchTimeEstimateIsAMovingAverage) {
  BatchPolicy policy(OptionsWith(16, kMs));
  policy.ObserveBatchTime(10 * kMs);
  EXPECT_EQ(policy.BatchTimeEstimate(), 10 * kMs) << "the first batch sets it";
  policy.ObserveBatchTime(20 * kMs);
  // 0.2 × 20 ms + 0.8 × 10 ms; the double weights round to the nanosecond.
  EXPECT_NEAR(absl::ToDoubleMilliseconds(policy.BatchTimeEstimate()), 12.0, 1e-5);
}

TEST(BatcherOptionsTest, ValidateNamesTheKey) {
  BatcherOptions options;
  EXPECT_TRUE(options.Validate().ok());
  options.max_batch_scenes = 0;
  EXPECT_NE(options.Validate().message().find("batching.max_batch_scenes"), std::string::npos);
  options = BatcherOptions();
  options.max_batch_delay = -kMs;
  EXPECT_NE(options.Validate().message().find("batching.max_batch_delay_ms"), std::string::npos);
}

}  // namespace
}  // namespace hivt::serving
