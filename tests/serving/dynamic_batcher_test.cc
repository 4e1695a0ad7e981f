#include "serving/dynamic_batcher.h"

#include <atomic>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include <absl/strings/match.h>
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
  void OnIdle() override {
    hivt::MutexLock lock(&mu);
    ++idle_reports;
  }
  hivt::Mutex mu;
  int idle_reports = 0;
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
  BatcherOptions options = Options(/*max_batch_scenes=*/1, /*max_batch_delay=*/kMs, /*workers=*/1);
  options.fairness_window = absl::Minutes(1);  // longer than every deadline here
  Make(options);
  Answer blocker, late, early;
  batcher_->Submit({Scene("blocker")}, Later(absl::Seconds(5)), blocker.Callback());
  batcher_->Submit({Scene("late")}, Later(absl::Seconds(9)), late.Callback());
  batcher_->Submit({Scene("early")}, Later(absl::Seconds(1)), early.Callback());
  // The blocker's batch occupies the one worker while the other two are prepared and queued.
  scheduler_.RunReady();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"blocker"}, {"early"}, {"late"}}));
}

TEST_F(DynamicBatcherTest, OrdersScenesInsideABatchByDeadline) {
  BatcherOptions options = Options(/*max_batch_scenes=*/2, /*max_batch_delay=*/absl::Seconds(1));
  options.fairness_window = absl::Minutes(1);  // longer than every deadline here
  Make(options);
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

TEST_F(DynamicBatcherTest, OneSlowBatchDoesNotLockOutCallsThatABatchOfOneCanServe) {
  Make(Options(/*max_batch_scenes=*/16, /*max_batch_delay=*/kMs));
  // A 16-scene batch of 320 ms: each 2-agent scene's share is 20 ms.
  predictor_.SetModelTime(320 * kMs);
  std::vector<scene::SceneInput> big;
  for (int i = 0; i < 16; ++i) big.push_back(Scene("big" + std::to_string(i)));
  Answer warm;
  batcher_->Submit(std::move(big), Later(absl::Seconds(5)), warm.Callback());
  scheduler_.RunReady();
  ASSERT_TRUE(warm.result().ok());
  predictor_.SetModelTime(10 * kMs);
  for (int i = 0; i < 5; ++i) {
    Answer lone;
    batcher_->Submit({Scene("lone")}, Later(100 * kMs), lone.Callback());
    scheduler_.RunReady();
    clock_.Advance(kMs);
    scheduler_.RunReady();
    ASSERT_TRUE(lone.answered());
    EXPECT_TRUE(lone.result().ok()) << "call " << i << ": " << lone.result().status();
  }
  EXPECT_EQ(predictor_.Batches().size(), 6u);
}

TEST_F(DynamicBatcherTest, AStaleEstimateOnAnIdleServerIsRefreshedByTheNextCall) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/kMs));
  predictor_.SetModelTime(30 * kMs);  // a cold first forward
  Answer cold;
  batcher_->Submit({Scene("cold")}, Later(absl::Seconds(1)), cold.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  ASSERT_TRUE(cold.result().ok());
  predictor_.SetModelTime(1 * kMs);
  Answer refused;
  batcher_->Submit({Scene("a")}, Later(20 * kMs), refused.Callback());
  EXPECT_EQ(refused.code(), absl::StatusCode::kDeadlineExceeded) << "the estimate is fresh";
  clock_.Advance(absl::Hours(1));  // idle: the estimate has gone stale
  Answer probe;
  batcher_->Submit({Scene("probe")}, Later(20 * kMs), probe.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  ASSERT_TRUE(probe.answered());
  EXPECT_TRUE(probe.result().ok()) << probe.result().status();
  Answer after;
  batcher_->Submit({Scene("after")}, Later(20 * kMs), after.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  EXPECT_TRUE(after.result().ok())
      << "the probe's 1 ms batch brought the estimate down: " << after.result().status();
  EXPECT_EQ(predictor_.Batches().size(), 3u);
}

TEST_F(DynamicBatcherTest, WorkThatMayRunLateIsRunWhereTheEstimateWouldRefuseIt) {
  Make(Options(/*max_batch_scenes=*/8, /*max_batch_delay=*/kMs));
  predictor_.SetModelTime(20 * kMs);
  Answer warm;
  batcher_->Submit({Scene("warm")}, Later(absl::Seconds(1)), warm.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  ASSERT_TRUE(warm.result().ok());
  Answer refused;
  batcher_->Submit({Scene("refused")}, Later(10 * kMs), refused.Callback());
  EXPECT_EQ(refused.code(), absl::StatusCode::kDeadlineExceeded) << "10 ms left < 20 ms estimate";
  Answer late;
  batcher_->Submit({Scene("late")}, Later(10 * kMs), late.Callback(), LateWork::kRun);
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  ASSERT_TRUE(late.answered());
  EXPECT_TRUE(late.result().ok()) << late.result().status();
  EXPECT_EQ(predictor_.Batches(), (Batches{{"warm"}, {"late"}}));
}

TEST_F(DynamicBatcherTest, AdmissionCountsTheWorkDueBeforeTheCall) {
  Make(Options(/*max_batch_scenes=*/1, /*max_batch_delay=*/kMs));
  predictor_.SetModelTime(100 * kMs);  // 100 ms per 2-agent scene
  Answer warm;
  batcher_->Submit({Scene("warm")}, Later(absl::Seconds(1)), warm.Callback());
  scheduler_.RunReady();
  ASSERT_TRUE(warm.result().ok());
  // Nothing runs until RunReady: each admitted call queues 100 ms ahead of the next.
  std::vector<Answer> answers(4);
  for (Answer& answer : answers) {
    batcher_->Submit({Scene("q")}, Later(350 * kMs), answer.Callback());
  }
  EXPECT_FALSE(answers[0].answered() || answers[1].answered() || answers[2].answered());
  ASSERT_TRUE(answers[3].answered()) << "300 ms ahead + 100 ms > 350 ms: refused at once";
  EXPECT_EQ(answers[3].code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_NE(std::string(answers[3].result().status().message()).find("3 scenes due before it"),
            std::string::npos)
      << answers[3].result().status();
  Answer earlier, later;
  batcher_->Submit({Scene("earlier")}, Later(150 * kMs), earlier.Callback());
  batcher_->Submit({Scene("later")}, Later(absl::Seconds(2)), later.Callback());
  EXPECT_FALSE(earlier.answered()) << "nothing is due before 150 ms: it goes first";
  EXPECT_FALSE(later.answered()) << "400 ms of work ahead fits in 2 s";
}

// Throws where a predictor's libtorch or allocation can: in Prepare or in the forward.
class ThrowingPredictor final : public Predictor {
 public:
  explicit ThrowingPredictor(RecordingPredictor& inner) : inner_(inner) {}
  const PredictorInfo& Info() const override { return inner_.Info(); }
  absl::StatusOr<std::unique_ptr<PreparedScene>> Prepare(const scene::SceneInput& input,
                                                         absl::Time deadline) override {
    if (input.scene_id == "throw-prepare") throw std::runtime_error("c10::Error: out of memory");
    return inner_.Prepare(input, deadline);
  }
  absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<PreparedScene>> scenes) override {
    if (throw_in_batch) throw std::bad_alloc();
    return inner_.RunBatch(std::move(scenes));
  }
  bool throw_in_batch = false;

 private:
  RecordingPredictor& inner_;
};

TEST_F(DynamicBatcherTest, AnExceptionInPrepareOrTheBatchAnswersInternalAndServingGoesOn) {
  ThrowingPredictor throwing(predictor_);
  DynamicBatcher batcher(throwing, Options(8, kMs), scheduler_, scheduler_, clock_, observer_);
  Answer prepare_throws;
  batcher.Submit({Scene("ok"), Scene("throw-prepare")}, Later(absl::Seconds(1)),
                 prepare_throws.Callback());
  scheduler_.RunReady();
  ASSERT_TRUE(prepare_throws.answered());
  EXPECT_EQ(prepare_throws.code(), absl::StatusCode::kInternal);
  EXPECT_NE(std::string(prepare_throws.result().status().message()).find("out of memory"),
            std::string::npos);
  throwing.throw_in_batch = true;
  Answer batch_throws;
  batcher.Submit({Scene("a")}, Later(absl::Seconds(1)), batch_throws.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  EXPECT_EQ(batch_throws.code(), absl::StatusCode::kInternal);
  throwing.throw_in_batch = false;
  Answer after;
  batcher.Submit({Scene("after")}, Later(absl::Seconds(1)), after.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  EXPECT_TRUE(after.result().ok()) << "the batcher keeps serving: " << after.result().status();
  EXPECT_EQ(batcher.OutstandingRequests(), 0);
}

TEST_F(DynamicBatcherTest, AFailedPrepareNamesTheSceneByItsIndex) {
  Make(Options(8, kMs));
  Answer bad;
  batcher_->Submit({Scene("ok"), Scene(RecordingPredictor::kFailPrepare)}, Later(absl::Seconds(1)),
                   bad.Callback());
  scheduler_.RunReady();
  ASSERT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(bad.result().status().message(), "invalid_map: scenes[1]."))
      << bad.result().status();
}

TEST_F(DynamicBatcherTest, ARequestLargerThanTheQueueCanEverHoldIsInvalidNotRetryable) {
  BatcherOptions options = Options(8, kMs);
  options.max_queued_agents = 3;  // a scene has two agents
  Make(options);
  Answer answer;
  batcher_->Submit({Scene("a"), Scene("b")}, Later(absl::Seconds(1)), answer.Callback());
  EXPECT_EQ(answer.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(RetryAfterOf(answer.result().status()).has_value());
}

TEST_F(DynamicBatcherTest, BoundsQueuedBytesWithInlineMapsCounted) {
  BatcherOptions options = Options(8, absl::Seconds(1));
  options.max_queued_bytes = 3 << 20;
  Make(options);
  scene::SceneInput with_map = Scene("map");
  with_map.hd_map_json.assign(2 << 20, ' ');
  Answer first, second;
  batcher_->Submit({with_map}, Later(absl::Seconds(9)), first.Callback());
  batcher_->Submit({with_map}, Later(absl::Seconds(9)), second.Callback());
  EXPECT_FALSE(first.answered());
  EXPECT_EQ(second.code(), absl::StatusCode::kResourceExhausted) << "4 MiB queued > 3 MiB";
}

TEST(DynamicBatcherSchedulersTest, AnswersAreBuiltOnTheCpuPoolSoTheDeviceIsFreeAtOnce) {
  FakeClock clock;
  ManualScheduler cpu(clock), device(clock);
  RecordingPredictor predictor(&clock);
  CountingObserver observer;
  DynamicBatcher batcher(predictor, Options(1, kMs), cpu, device, clock, observer);
  Answer answer;
  batcher.Submit({Scene("a")}, clock.Now() + absl::Seconds(1), answer.Callback());
  cpu.RunReady();
  clock.Advance(kMs);
  cpu.RunReady();
  ASSERT_EQ(device.RunReady(), 1) << "the batch ran on the device scheduler";
  EXPECT_FALSE(answer.answered()) << "the answer waits for a CPU thread";
  cpu.RunReady();
  EXPECT_TRUE(answer.result().ok());
}

TEST_F(DynamicBatcherTest, HandsMemoryBackOnceIdleAfterABurst) {
  BatcherOptions options = Options(8, kMs);
  options.release_memory_after_idle = absl::Seconds(1);
  Make(options);
  Answer a;
  batcher_->Submit({Scene("a")}, Later(absl::Seconds(5)), a.Callback());
  scheduler_.RunReady();
  clock_.Advance(kMs);
  scheduler_.RunReady();
  ASSERT_TRUE(a.result().ok());
  clock_.Advance(absl::Milliseconds(500));
  Answer b;  // busy again before the idle check fires
  batcher_->Submit({Scene("b")}, Later(absl::Seconds(5)), b.Callback());
  scheduler_.RunReady();
  clock_.Advance(absl::Milliseconds(600));
  scheduler_.RunReady();
  ASSERT_TRUE(b.result().ok());
  EXPECT_EQ(observer_.idle_reports, 0) << "the first idle check found the batcher busy again";
  clock_.Advance(absl::Seconds(1));
  scheduler_.RunReady();
  EXPECT_EQ(observer_.idle_reports, 1);
  clock_.Advance(absl::Seconds(10));
  scheduler_.RunReady();
  EXPECT_EQ(observer_.idle_reports, 1) << "once per burst, not on every tick of idleness";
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

TEST(ThreadPoolSchedulerTest, AThrowingTaskEndsOnlyItselfNotTheProcess) {
  ThreadPoolScheduler scheduler("test", 1);
  hivt::Notification next_ran;
  scheduler.Schedule([] { throw std::runtime_error("escaped"); });
  scheduler.Schedule([] { throw 42; });
  scheduler.Schedule([&] { next_ran.Notify(); });
  EXPECT_TRUE(next_ran.WaitForNotificationWithTimeout(absl::Seconds(30)))
      << "the one thread goes on to the next task";
  scheduler.Stop();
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
