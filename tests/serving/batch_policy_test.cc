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
  ASSERT_TRUE(policy.Reserve(1, scene.queued_agents, scene.queued_bytes));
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

TEST(BatchPolicyTest, ABatchHoldsOneModelKeyAndTheOtherKeysWaitForTheirOwn) {
  BatchPolicy policy(OptionsWith(/*max_batch_scenes=*/8, /*max_batch_delay=*/absl::Seconds(1)));
  for (const int model_key : {2, 0, 2, 0, 2}) {
    QueuedScene scene = MakeQueuedScene(kStart);
    scene.model_key = model_key;
    scene.index = static_cast<int>(policy.QueuedScenes());
    Enqueue(policy, std::move(scene));
  }
  policy.SetFlushing(true);
  std::optional<std::vector<QueuedScene>> first = policy.TakeBatch(kStart);
  ASSERT_TRUE(first.has_value());
  ASSERT_EQ(first->size(), 3u) << "the most urgent scene's key: scenes 0, 2, 4";
  for (size_t i = 0; i < first->size(); ++i) {
    EXPECT_EQ((*first)[i].model_key, 2);
    EXPECT_EQ((*first)[i].index, static_cast<int>(2 * i)) << "queue order within the key";
  }
  std::optional<std::vector<QueuedScene>> second = policy.TakeBatch(kStart);
  ASSERT_TRUE(second.has_value());
  ASSERT_EQ(second->size(), 2u);
  EXPECT_EQ((*second)[0].model_key, 0);
  EXPECT_EQ(policy.QueuedScenes(), 0);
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
  BatcherOptions options = OptionsWith(/*max_batch_scenes=*/3, absl::Seconds(1));
  options.fairness_window = absl::Minutes(1);  // longer than every deadline here
  BatchPolicy policy(options);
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
  policy.ObserveBatch(/*agents=*/1, 10 * kMs);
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
  policy.ObserveBatch(/*agents=*/1, 10 * kMs);
  Enqueue(policy, MakeQueuedScene(kStart, kStart + 20 * kMs));
  EXPECT_FALSE(policy.TakeBatch(kStart).has_value()) << "slack 10 ms > 5 ms delay";
  EXPECT_EQ(policy.NextDecisionTime(kStart), kStart + 5 * kMs)
      << "the max-delay and the urgency points coincide";
  EXPECT_TRUE(policy.TakeBatch(kStart + 5 * kMs).has_value());
}

TEST(BatchPolicyTest, NextDecisionTimeIncludesTheDropPointWhenTheCutPointHasPassed) {
  BatchPolicy policy(OptionsWith(16, /*max_batch_delay=*/5 * kMs));
  policy.ObserveBatch(/*agents=*/1, 10 * kMs);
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
  EXPECT_TRUE(policy.Reserve(3, 30, 0));
  EXPECT_FALSE(policy.Reserve(2, 2, 0)) << "5 scenes > 4";
  EXPECT_FALSE(policy.Reserve(1, 71, 0)) << "101 agents > 100";
  EXPECT_EQ(policy.ReservedScenes(), 3) << "a refused request reserves nothing";
  EXPECT_TRUE(policy.Reserve(1, 70, 0));
  policy.Unreserve(4, 100, 0);
  EXPECT_TRUE(policy.Reserve(4, 100, 0));
}

TEST(BatchPolicyTest, ReserveRefusesBeyondTheByteBound) {
  BatcherOptions options = OptionsWith(16, kMs);
  options.max_queued_bytes = 8 << 20;
  BatchPolicy policy(options);
  EXPECT_TRUE(policy.Reserve(1, 1, 6 << 20));
  EXPECT_FALSE(policy.Reserve(1, 1, 3 << 20)) << "9 MiB > 8 MiB";
  EXPECT_EQ(policy.ReservedBytes(), 6 << 20) << "a refused request reserves nothing";
  policy.Unreserve(1, 1, 6 << 20);
  EXPECT_TRUE(policy.Reserve(1, 1, 3 << 20));
}

TEST(BatchPolicyTest, RetryAfterGrowsWithTheQueueAndTheBatchTime) {
  BatcherOptions options = OptionsWith(/*max_batch_scenes=*/4, /*max_batch_delay=*/2 * kMs);
  BatchPolicy policy(options);
  EXPECT_EQ(policy.RetryAfter(), 2 * kMs) << "no estimate yet: the batch delay";
  policy.ObserveBatch(/*agents=*/1, 10 * kMs);  // 5 ms per batch + 5 ms per agent
  policy.ObserveBatch(/*agents=*/3, 20 * kMs);
  ASSERT_TRUE(policy.Reserve(8, 8, 0));
  EXPECT_EQ(policy.RetryAfter(), 52 * kMs) << "two batches and 8 agents ahead plus the delay";
}

TEST(BatchCostModelTest, FitsAFixedPartPerBatchAndAPartPerAgent) {
  BatchCostModel model;
  EXPECT_EQ(model.Estimate(1, 100), absl::ZeroDuration()) << "no observation yet";
  model.Observe(/*agents=*/1, 10 * kMs);
  model.Observe(/*agents=*/3, 20 * kMs);
  EXPECT_NEAR(model.per_batch_s(), 0.005, 1e-9);
  EXPECT_NEAR(model.per_agent_s(), 0.005, 1e-9);
  EXPECT_NEAR(absl::ToDoubleMilliseconds(model.Estimate(2, 10)), 60.0, 1e-6);
}

TEST(BatchCostModelTest, OneLargeBatchDoesNotMakeASmallOneLookSlow) {
  // A 16-scene batch of 94-agent scenes took 532 ms: a lone 94-agent scene is estimated at a
  // sixteenth of it, not at 532 ms (which refused every call with a 489 ms deadline).
  BatchCostModel model;
  model.Observe(/*agents=*/16 * 94, 532 * kMs);
  EXPECT_NEAR(absl::ToDoubleMilliseconds(model.Estimate(1, 94)), 532.0 / 16, 1e-6);
}

TEST(BatchCostModelTest, FollowsTheNewestBatchesAndStaysNonNegative) {
  BatchCostModel model;
  for (int i = 0; i < 5; ++i) model.Observe(/*agents=*/10, 100 * kMs);
  for (int i = 0; i < 20; ++i) model.Observe(/*agents=*/10, 10 * kMs);
  EXPECT_LT(absl::ToDoubleMilliseconds(model.Estimate(1, 10)), 12.0)
      << "the old slow batches have faded out";
  BatchCostModel noisy;  // more agents, less time: no negative part per agent
  noisy.Observe(/*agents=*/1, 30 * kMs);
  noisy.Observe(/*agents=*/9, 10 * kMs);
  EXPECT_GE(noisy.per_agent_s(), 0.0);
  EXPECT_GE(noisy.per_batch_s(), 0.0);
  EXPECT_GT(noisy.Estimate(1, 1), absl::ZeroDuration());
}

TEST(BatchPolicyTest, ExpiresEachSceneByItsOwnCost) {
  BatchPolicy policy(OptionsWith(16, absl::Seconds(1)));
  policy.ObserveBatch(/*agents=*/1, 1 * kMs);
  policy.ObserveBatch(/*agents=*/11, 11 * kMs);  // 1 ms per agent
  Enqueue(policy, MakeQueuedScene(kStart, kStart + 20 * kMs, /*request_id=*/1, /*agents=*/2));
  Enqueue(policy, MakeQueuedScene(kStart, kStart + 30 * kMs, /*request_id=*/2, /*agents=*/50));
  std::vector<QueuedScene> expired = policy.TakeExpired(kStart);
  ASSERT_EQ(expired.size(), 1u);
  EXPECT_EQ(expired[0].request_id, 2u) << "50 agents take 50 ms > 30 ms; 2 agents fit in 20 ms";
  EXPECT_EQ(policy.NextDecisionTime(kStart + 10 * kMs), kStart + 18 * kMs)
      << "the small scene's own drop point";
}

TEST(BatchPolicyTest, AProbeIsDroppedOnlyOnceItsDeadlinePassed) {
  BatchPolicy policy(OptionsWith(16, absl::Seconds(1)));
  policy.ObserveBatch(/*agents=*/1, 100 * kMs);
  QueuedScene probe = MakeQueuedScene(kStart, kStart + 20 * kMs);
  probe.probe = true;
  Enqueue(policy, std::move(probe));
  EXPECT_TRUE(policy.TakeExpired(kStart).empty()) << "a stale 100 ms estimate does not drop it";
  EXPECT_EQ(policy.TakeExpired(kStart + 20 * kMs).size(), 1u);
}

TEST(BatchPolicyTest, ASceneWithoutDeadlineIsNotStarvedByAStreamOfDeadlines) {
  BatcherOptions options = OptionsWith(/*max_batch_scenes=*/1, /*max_batch_delay=*/kMs);
  options.fairness_window = 50 * kMs;
  BatchPolicy policy(options);
  Enqueue(policy, MakeQueuedScene(kStart, absl::InfiniteFuture(), /*request_id=*/0));
  // One scene due in 30 ms arrives every 10 ms and one batch runs per tick.
  int ran_at_tick = -1;
  for (int tick = 0; tick < 20 && ran_at_tick < 0; ++tick) {
    const absl::Time now = kStart + tick * 10 * kMs;
    Enqueue(policy, MakeQueuedScene(now, now + 30 * kMs, /*request_id=*/tick + 1));
    std::optional<std::vector<QueuedScene>> batch = policy.TakeBatch(now + kMs);
    ASSERT_TRUE(batch.has_value());
    if ((*batch)[0].request_id == 0) ran_at_tick = tick;
  }
  EXPECT_GE(ran_at_tick, 0) << "the scene without a deadline never ran";
  EXPECT_EQ(ran_at_tick, 2) << "served once its wait reached the fairness window (50 ms)";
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
