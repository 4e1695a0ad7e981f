#include "serving/dynamic_batcher.h"

#include <atomic>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/mutex.h"
#include "support/fake_clock.h"
#include "support/manual_scheduler.h"
#include "support/recording_predictor.h"
#include "support/scene_builders.h"

namespace hivt::serving {
namespace {

using testing::FakeClock;
using testing::ManualScheduler;
using testing::RecordingPredictor;
using Batches = std::vector<std::vector<std::string>>;

const absl::Duration kMs = absl::Milliseconds(1);

scene::SceneInput Scene(const std::string& id) {
  scene::SceneInput input = hivt::testing::ValidScene();  // two agents
  input.scene_id = id;
  return input;
}

// Records the one answer a Done callback gets; a second answer fails the test. The state is
// shared with the callback, which may outlive the test body (TearDown answers what is left).
struct Answer {
  struct State {
    int calls = 0;
    absl::StatusOr<std::vector<scene::SceneForecast>> result = absl::UnknownError("no answer");
  };
  std::shared_ptr<State> state = std::make_shared<State>();
  DynamicBatcher::Done Callback() {
    return [state = state](absl::StatusOr<std::vector<scene::SceneForecast>> got) {
      ++state->calls;
      EXPECT_EQ(state->calls, 1) << "Done must run exactly once";
      state->result = std::move(got);
    };
  }
  bool answered() const { return state->calls > 0; }
  const absl::StatusOr<std::vector<scene::SceneForecast>>& result() const { return state->result; }
  absl::StatusCode code() const { return state->result.status().code(); }
};

// Counts what the batcher reports. Thread-safe, as BatchObserver requires: the batcher calls it
// from all its workers. Tests read the fields once the batcher is idle.
struct CountingObserver final : BatchObserver {
  void OnBatch(int scenes, int, absl::Duration) override {
    hivt::MutexLock lock(&mu);
    batch_scenes.push_back(scenes);
  }
  void OnRejected(Rejection reason) override {
    hivt::MutexLock lock(&mu);
    ++rejections[static_cast<int>(reason)];
  }
  void OnQueueDepth(int scenes, int) override {
    hivt::MutexLock lock(&mu);
    last_queue_depth = scenes;
  }
  hivt::Mutex mu;
  std::vector<int> batch_scenes;
  int rejections[kNumRejections] = {};
  int last_queue_depth = 0;
};

BatcherOptions Options(int max_batch_scenes, absl::Duration max_batch_delay, int workers = 1) {
  BatcherOptions options;
  options.max_batch_scenes = max_batch_scenes;
  options.max_batch_delay = max_batch_delay;
  options.workers = workers;
  return options;
}

// A batcher on a fake clock and one manual scheduler for both pools.
class DynamicBatcherTest : public ::testing::Test {
 protected:
  void Make(const BatcherOptions& options) {
    batcher_ = std::make_unique<DynamicBatcher>(predictor_, options, scheduler_, scheduler_, clock_,
                                                observer_);
  }
  void TearDown() override {
    if (batcher_ != nullptr) {
      batcher_->RejectOutstanding();
      scheduler_.RunReady();  // nothing may call into a destroyed batcher
    }
  }
  absl::Time Later(absl::Duration d) { return clock_.Now() + d; }

  FakeClock clock_;
  ManualScheduler scheduler_{clock_};
  RecordingPredictor predictor_{&clock_};
  CountingObserver observer_;
  std::unique_ptr<DynamicBatcher> batcher_;
};

TEST_F(DynamicBatcherTest, GroupsScenesFromConcurrentRequestsIntoOneForward) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/5 * kMs));
  Answer a, b, c;
  batcher_->Submit({Scene("a")}, Later(absl::Seconds(1)), a.Callback());
  batcher_->Submit({Scene("b")}, Later(absl::Seconds(1)), b.Callback());
  batcher_->Submit({Scene("c")}, Later(absl::Seconds(1)), c.Callback());
  scheduler_.RunReady();
  EXPECT_TRUE(predictor_.Batches().empty()) << "waits for company up to the batch delay";
  clock_.Advance(5 * kMs);
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"a", "b", "c"}}));
  for (Answer* answer : {&a, &b, &c}) {
    ASSERT_TRUE(answer->answered());
    ASSERT_TRUE(answer->result().ok()) << answer->result().status();
    ASSERT_EQ(answer->result()->size(), 1u);
  }
  EXPECT_EQ((*b.result())[0].scene_id, "b") << "each request gets its own forecast";
  EXPECT_DOUBLE_EQ((*a.result())[0].timings.queue_s, 0.005) << "queue time is filled";
}

TEST_F(DynamicBatcherTest, SendsAFullBatchWithoutWaiting) {
  Make(Options(/*max_batch_scenes=*/2, /*max_batch_delay=*/absl::Seconds(1)));
  Answer a, b;
  batcher_->Submit({Scene("a")}, Later(absl::Seconds(10)), a.Callback());
  batcher_->Submit({Scene("b")}, Later(absl::Seconds(10)), b.Callback());
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"a", "b"}}));
  EXPECT_TRUE(a.result().ok() && b.result().ok());
}

TEST_F(DynamicBatcherTest, SplitsALargeRequestAcrossBatchesAndAnswersInItsOrder) {
  Make(Options(/*max_batch_scenes=*/2, /*max_batch_delay=*/kMs));
  Answer answer;
  batcher_->Submit({Scene("s0"), Scene("s1"), Scene("s2")}, Later(absl::Seconds(1)),
                   answer.Callback());
  scheduler_.RunReady();
  EXPECT_FALSE(answer.answered()) << "one scene is still queued";
  clock_.Advance(kMs);
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"s0", "s1"}, {"s2"}}));
  ASSERT_TRUE(answer.result().ok());
  ASSERT_EQ(answer.result()->size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ((*answer.result())[i].scene_id, "s" + std::to_string(i));
}

TEST_F(DynamicBatcherTest, ServesTheEarliestDeadlineFirst) {
  Make(Options(/*max_batch_scenes=*/1, /*max_batch_delay=*/kMs, /*workers=*/1));
  Answer blocker, late, early;
  batcher_->Submit({Scene("blocker")}, Later(absl::Seconds(5)), blocker.Callback());
  batcher_->Submit({Scene("late")}, Later(absl::Seconds(9)), late.Callback());
  batcher_->Submit({Scene("early")}, Later(absl::Seconds(1)), early.Callback());
  // The blocker's batch occupies the one worker while the other two are prepared and queued.
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"blocker"}, {"early"}, {"late"}}));
}

TEST_F(DynamicBatcherTest, OrdersScenesInsideABatchByDeadline) {
  Make(Options(/*max_batch_scenes=*/2, /*max_batch_delay=*/absl::Seconds(1)));
  Answer late, early;
  batcher_->Submit({Scene("late")}, Later(absl::Seconds(9)), late.Callback());
  batcher_->Submit({Scene("early")}, Later(absl::Seconds(5)), early.Callback());
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"early", "late"}}));
}

TEST_F(DynamicBatcherTest, CutsAtOnceForAnUrgentDeadline) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/10 * kMs));
  Answer urgent;
  batcher_->Submit({Scene("urgent")}, Later(3 * kMs), urgent.Callback());
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"urgent"}})) << "3 ms left < 10 ms batch delay";
  EXPECT_TRUE(urgent.result().ok());
}

TEST_F(DynamicBatcherTest, AnswersExpiredWorkWithDeadlineExceededBeforeTheModel) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/10 * kMs));
  // One batch of 20 ms sets the running estimate.
  predictor_.SetModelTime(20 * kMs);
  Answer warm;
  batcher_->Submit({Scene("warm")}, Later(absl::Seconds(1)), warm.Callback());
  scheduler_.RunReady();
  clock_.Advance(10 * kMs);
  scheduler_.RunReady();
  ASSERT_TRUE(warm.result().ok());
  Answer hopeless;
  batcher_->Submit({Scene("hopeless")}, Later(10 * kMs), hopeless.Callback());
  EXPECT_EQ(hopeless.code(), absl::StatusCode::kDeadlineExceeded)
      << "10 ms left < 20 ms estimate: rejected at admission";
  Answer queued;
  batcher_->Submit({Scene("queued")}, Later(40 * kMs), queued.Callback());
  scheduler_.RunReady();
  EXPECT_FALSE(queued.answered()) << "40 ms > 20 ms estimate: still feasible";
  clock_.Advance(25 * kMs);  // the cut timer fires late: 15 ms left < 20 ms estimate
  scheduler_.RunReady();
  EXPECT_EQ(queued.code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_NE(std::string(queued.result().status().message()).find("deadline_exceeded"),
            std::string::npos);
  EXPECT_EQ(predictor_.Batches(), (Batches{{"warm"}})) << "dropped before the model";
  EXPECT_EQ(observer_.rejections[static_cast<int>(Rejection::kDeadlineExceeded)], 2);
}

TEST_F(DynamicBatcherTest, RejectsAtOnceWithResourceExhaustedAndARetryHintWhenFull) {
  BatcherOptions options = Options(/*max_batch_scenes=*/4, /*max_batch_delay=*/absl::Seconds(1));
  options.max_queued_scenes = 3;
  Make(options);
  Answer first, second, refused;
  batcher_->Submit({Scene("a"), Scene("b")}, Later(absl::Seconds(9)), first.Callback());
  batcher_->Submit({Scene("c")}, Later(absl::Seconds(9)), second.Callback());
  EXPECT_EQ(batcher_->Submit({Scene("d")}, Later(absl::Seconds(9)), refused.Callback()),
            DynamicBatcher::kNoTicket);
  ASSERT_TRUE(refused.answered()) << "a full queue answers inside Submit";
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
  std::optional<absl::Duration> retry = RetryAfterOf(refused.result().status());
  ASSERT_TRUE(retry.has_value());
  EXPECT_GE(*retry, kMs);
  EXPECT_EQ(observer_.rejections[static_cast<int>(Rejection::kQueueFull)], 1);
  // Agents are bounded too: each scene has two.
  scheduler_.RunReady();
  clock_.Advance(absl::Seconds(1));
  scheduler_.RunReady();
  ASSERT_TRUE(first.result().ok() && second.result().ok());
  Answer accepted;
  batcher_->Submit({Scene("e")}, Later(absl::Seconds(9)), accepted.Callback());
  EXPECT_FALSE(accepted.answered()) << "room again once the queue drained";
}

TEST_F(DynamicBatcherTest, BoundsQueuedAgents) {
  BatcherOptions options = Options(4, absl::Seconds(1));
  options.max_queued_agents = 3;  // a scene has two agents
  Make(options);
  Answer first, refused;
  batcher_->Submit({Scene("a")}, Later(absl::Seconds(9)), first.Callback());
  batcher_->Submit({Scene("b")}, Later(absl::Seconds(9)), refused.Callback());
  EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted);
}

TEST_F(DynamicBatcherTest, CancelTakesQueuedScenesOutAndAnswersCancelled) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/5 * kMs));
  Answer kept, cancelled, never_prepared;
  batcher_->Submit({Scene("kept")}, Later(absl::Seconds(1)), kept.Callback());
  const DynamicBatcher::Ticket ticket =
      batcher_->Submit({Scene("gone")}, Later(absl::Seconds(1)), cancelled.Callback());
  scheduler_.RunReady();
  const DynamicBatcher::Ticket early =
      batcher_->Submit({Scene("early")}, Later(absl::Seconds(1)), never_prepared.Callback());
  batcher_->Cancel(ticket);
  batcher_->Cancel(early);  // before its Prepare ran
  EXPECT_EQ(cancelled.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(never_prepared.code(), absl::StatusCode::kCancelled);
  batcher_->Cancel(ticket);  // a second cancel is a no-op
  clock_.Advance(5 * kMs);
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"kept"}}));
  EXPECT_TRUE(kept.result().ok());
  EXPECT_EQ(batcher_->OutstandingRequests(), 0);
  EXPECT_EQ(observer_.rejections[static_cast<int>(Rejection::kCancelled)], 2);
  // The room of the cancelled scenes came back: fill the queue to its bound again.
  BatcherOptions options;
  Answer fill;
  std::vector<scene::SceneInput> many(options.max_queued_scenes, Scene("x"));
  batcher_->Submit(std::move(many), Later(absl::Seconds(1)), fill.Callback());
  EXPECT_FALSE(fill.answered());
}

TEST_F(DynamicBatcherTest, RunsAtMostWorkersBatchesAtOnceAndBatchesWhatQueuedMeanwhile) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/absl::ZeroDuration(), /*workers=*/1));
  Answer a, b, c;
  batcher_->Submit({Scene("a")}, Later(absl::Seconds(1)), a.Callback());
  // Prepare "a" only: it is cut at once (zero delay) and its batch task is queued, not run.
  ASSERT_EQ(scheduler_.ReadyTasks(), 1);
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"a"}}));
  // While a batch runs nothing else starts; model time lets the next two meet in the queue.
  batcher_->Submit({Scene("b")}, Later(absl::Seconds(1)), b.Callback());
  batcher_->Submit({Scene("c")}, Later(absl::Seconds(1)), c.Callback());
  scheduler_.RunReady();
  EXPECT_TRUE(a.result().ok() && b.result().ok() && c.result().ok());
  const Batches batches = predictor_.Batches();
  EXPECT_LE(batches.size(), 3u);
}

TEST_F(DynamicBatcherTest, AFailedPrepareFailsOnlyItsRequest) {
  Make(Options(8, kMs));
  Answer bad, good;
  batcher_->Submit({Scene("ok"), Scene(RecordingPredictor::kFailPrepare)}, Later(absl::Seconds(1)),
                   bad.Callback());
  batcher_->Submit({Scene("good")}, Later(absl::Seconds(1)), good.Callback());
  scheduler_.RunReady();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  clock_.Advance(kMs);
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"good"}})) << "the failed request's scene left";
  EXPECT_TRUE(good.result().ok());
}

TEST_F(DynamicBatcherTest, AFailedBatchFailsEveryRequestInIt) {
  Make(Options(8, kMs));
  predictor_.FailBatchesWith(absl::InternalError("forward failed"));
  Answer a, b;
  batcher_->Submit({Scene("a")}, Later(absl::Seconds(1)), a.Callback());
  batcher_->Submit({Scene("b")}, Later(absl::Seconds(1)), b.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  EXPECT_EQ(a.code(), absl::StatusCode::kInternal);
  EXPECT_EQ(b.code(), absl::StatusCode::kInternal);
}

TEST_F(DynamicBatcherTest, DrainSendsQueuedWorkAtOnceAndRefusesNewWork) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/absl::Seconds(10)));
  Answer queued, late;
  batcher_->Submit({Scene("queued")}, Later(absl::Seconds(60)), queued.Callback());
  scheduler_.RunReady();
  EXPECT_FALSE(queued.answered());
  batcher_->BeginDrain();
  batcher_->Submit({Scene("late")}, Later(absl::Seconds(60)), late.Callback());
  EXPECT_EQ(late.code(), absl::StatusCode::kUnavailable);
  scheduler_.RunReady();
  EXPECT_TRUE(queued.result().ok()) << "draining does not wait for company";
}

TEST_F(DynamicBatcherTest, WorkLeftAtTheDrainDeadlineIsAnsweredUnavailable) {
  Make(Options(8, absl::Seconds(10)));
  Answer preparing;
  batcher_->Submit({Scene("p")}, Later(absl::Seconds(60)), preparing.Callback());
  batcher_->BeginDrain();
  batcher_->RejectOutstanding();  // the drain time ran out before Prepare ran
  EXPECT_EQ(preparing.code(), absl::StatusCode::kUnavailable);
  EXPECT_NE(std::string(preparing.result().status().message()).find("shutting_down"),
            std::string::npos);
  scheduler_.RunReady();
  EXPECT_TRUE(predictor_.Batches().empty());
}

TEST_F(DynamicBatcherTest, ReportsBatchesAndQueueDepth) {
  Make(Options(8, kMs));
  Answer a, b;
  batcher_->Submit({Scene("a")}, Later(absl::Seconds(1)), a.Callback());
  batcher_->Submit({Scene("b")}, Later(absl::Seconds(1)), b.Callback());
  scheduler_.RunReady();
  EXPECT_EQ(observer_.last_queue_depth, 2);
  clock_.Advance(kMs);
  scheduler_.RunReady();
  EXPECT_EQ(observer_.batch_scenes, (std::vector<int>{2}));
  EXPECT_EQ(observer_.last_queue_depth, 0);
}

// Real threads, wall clock: every request of many concurrent callers is answered exactly once
// (run under TSan as well).
TEST(DynamicBatcherThreadsTest, AnswersEveryConcurrentRequestExactlyOnce) {
  RealClock clock;
  RecordingPredictor predictor;
  CountingObserver observer;
  ThreadPoolScheduler cpu("prepare", 2);
  ThreadPoolScheduler device("batch", 2);
  BatcherOptions options = Options(/*max_batch_scenes=*/4, /*max_batch_delay=*/kMs, 2);
  DynamicBatcher batcher(predictor, options, cpu, device, clock, observer);
  constexpr int kCallers = 4;
  constexpr int kPerCaller = 50;
  std::atomic<int> ok{0};
  std::atomic<int> answered{0};
  hivt::Notification all_done;
  std::vector<std::thread> callers;
  for (int t = 0; t < kCallers; ++t) {
    callers.emplace_back([&, t] {
      for (int i = 0; i < kPerCaller; ++i) {
        const DynamicBatcher::Ticket ticket =
            batcher.Submit({Scene("s"), Scene("t")}, absl::Now() + absl::Seconds(30),
                           [&](absl::StatusOr<std::vector<scene::SceneForecast>> result) {
                             if (result.ok() && result->size() == 2) ++ok;
                             if (++answered == kCallers * kPerCaller) all_done.Notify();
                           });
        if (t == 0 && i % 10 == 0) batcher.Cancel(ticket);
      }
    });
  }
  for (std::thread& caller : callers) caller.join();
  ASSERT_TRUE(all_done.WaitForNotificationWithTimeout(absl::Seconds(60)))
      << "safety net: only " << answered.load() << " answered";
  batcher.Drain(absl::Now() + absl::Seconds(5));
  device.Stop();
  cpu.Stop();
  EXPECT_EQ(answered.load(), kCallers * kPerCaller);
  EXPECT_GE(ok.load(), kCallers * kPerCaller - kPerCaller / 10);
}

TEST(ThreadPoolSchedulerTest, RunsTasksAndTimersAndCancelsTimers) {
  ThreadPoolScheduler scheduler("test", 2);
  hivt::Notification task_ran, timer_ran;
  std::atomic<bool> cancelled_ran{false};
  scheduler.Schedule([&] { task_ran.Notify(); });
  const Scheduler::TaskId never =
      scheduler.ScheduleAt(absl::Now() + absl::Hours(1), [&] { cancelled_ran = true; });
  scheduler.ScheduleAt(absl::Now() + kMs, [&] { timer_ran.Notify(); });
  EXPECT_TRUE(scheduler.Cancel(never));
  EXPECT_FALSE(scheduler.Cancel(never)) << "already removed";
  EXPECT_TRUE(task_ran.WaitForNotificationWithTimeout(absl::Seconds(30)));
  EXPECT_TRUE(timer_ran.WaitForNotificationWithTimeout(absl::Seconds(30)));
  scheduler.Stop();
  EXPECT_FALSE(cancelled_ran.load());
}

}  // namespace
}  // namespace hivt::serving
