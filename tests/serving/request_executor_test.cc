#include "serving/request_executor.h"

#include <absl/synchronization/notification.h>
#include <gtest/gtest.h>

#include "support/scene_builders.h"

namespace hivt::serving {
namespace {

struct NoFeatures final : PreparedScene {
  SceneCost Cost() const override { return {1, 0}; }
};

// Holds every RunBatch until released, so tests control what is running and what is queued.
class GatedPredictor final : public Predictor {
 public:
  const PredictorInfo& Info() const override { return info_; }
  absl::StatusOr<std::unique_ptr<PreparedScene>> Prepare(const scene::SceneInput&) override {
    return std::make_unique<NoFeatures>();
  }
  absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<PreparedScene>> scenes) override {
    if (!started_.HasBeenNotified()) started_.Notify();  // the first call only
    release_.WaitForNotification();
    return std::vector<scene::SceneForecast>(scenes.size());
  }
  void WaitUntilStarted() { started_.WaitForNotification(); }
  void Release() { release_.Notify(); }

 private:
  PredictorInfo info_;
  absl::Notification started_;
  absl::Notification release_;
};

// Records the one answer a Done callback gets.
struct Answer {
  absl::Notification done;
  absl::Status status;
  RequestExecutor::Done Callback() {
    return [this](absl::StatusOr<std::vector<scene::SceneForecast>> result) {
      status = result.status();
      done.Notify();
    };
  }
};

ExecutorOptions OneWorker(int max_queued) {
  ExecutorOptions options;
  options.worker_threads = 1;
  options.max_queued_requests = max_queued;
  return options;
}

const absl::Time kFarFuture = absl::InfiniteFuture();

TEST(RequestExecutorTest, RunsSubmittedWorkAndAnswersOnce) {
  GatedPredictor predictor;
  predictor.Release();
  RequestExecutor executor(predictor, OneWorker(4));
  Answer answer;
  executor.Submit({hivt::testing::ValidScene()}, kFarFuture, answer.Callback());
  answer.done.WaitForNotification();
  EXPECT_TRUE(answer.status.ok());
}

TEST(RequestExecutorTest, RejectsWithResourceExhaustedWhenTheQueueIsFull) {
  GatedPredictor predictor;
  RequestExecutor executor(predictor, OneWorker(1));
  Answer running, queued, rejected;
  executor.Submit({hivt::testing::ValidScene()}, kFarFuture, running.Callback());
  predictor.WaitUntilStarted();
  executor.Submit({hivt::testing::ValidScene()}, kFarFuture, queued.Callback());
  executor.Submit({hivt::testing::ValidScene()}, kFarFuture, rejected.Callback());
  ASSERT_TRUE(rejected.done.HasBeenNotified()) << "a full queue must answer at once";
  EXPECT_EQ(rejected.status.code(), absl::StatusCode::kResourceExhausted);
  predictor.Release();
  running.done.WaitForNotification();
  queued.done.WaitForNotification();
  EXPECT_TRUE(queued.status.ok());
}

TEST(RequestExecutorTest, AnswersDeadlineExceededForWorkThatExpiredInTheQueue) {
  GatedPredictor predictor;
  RequestExecutor executor(predictor, OneWorker(4));
  Answer running, expired;
  executor.Submit({hivt::testing::ValidScene()}, kFarFuture, running.Callback());
  predictor.WaitUntilStarted();
  executor.Submit({hivt::testing::ValidScene()}, absl::InfinitePast(), expired.Callback());
  predictor.Release();
  expired.done.WaitForNotification();
  EXPECT_EQ(expired.status.code(), absl::StatusCode::kDeadlineExceeded);
}

TEST(RequestExecutorTest, DrainFinishesRunningWorkAndRejectsWhatCannotRunInTime) {
  GatedPredictor predictor;
  auto executor = std::make_unique<RequestExecutor>(predictor, OneWorker(4));
  Answer running, queued, late;
  executor->Submit({hivt::testing::ValidScene()}, kFarFuture, running.Callback());
  predictor.WaitUntilStarted();
  executor->Submit({hivt::testing::ValidScene()}, kFarFuture, queued.Callback());
  std::thread release([&] {
    // The drain deadline has passed by the time the worker is free: queued work is rejected.
    queued.done.WaitForNotification();
    predictor.Release();
  });
  executor->Drain(absl::Now());
  release.join();
  running.done.WaitForNotification();
  EXPECT_TRUE(running.status.ok()) << "running work finishes during the drain";
  EXPECT_EQ(queued.status.code(), absl::StatusCode::kUnavailable);
  executor->Submit({hivt::testing::ValidScene()}, kFarFuture, late.Callback());
  ASSERT_TRUE(late.done.HasBeenNotified());
  EXPECT_EQ(late.status.code(), absl::StatusCode::kUnavailable) << "no new work while draining";
}

}  // namespace
}  // namespace hivt::serving
