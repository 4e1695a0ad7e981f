// RecordingPredictor: a Predictor double for batcher tests. Prepare costs one agent per input
// agent; RunBatch records which scenes it got, optionally advances a FakeClock by a model time,
// and answers each scene with an empty forecast carrying its scene_id. Thread-safe.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/error_reason.h"
#include "common/mutex.h"
#include "serving/predictor.h"
#include "support/fake_clock.h"

namespace hivt::testing {

class RecordingPredictor final : public serving::Predictor {
 public:
  // Scenes with this id fail in Prepare with INVALID_ARGUMENT.
  static constexpr const char* kFailPrepare = "fail-prepare";

  explicit RecordingPredictor(FakeClock* clock = nullptr) : clock_(clock) { info_.name = "fake"; }

  const serving::PredictorInfo& Info() const override { return info_; }

  absl::StatusOr<std::unique_ptr<serving::PreparedScene>> Prepare(
      const scene::SceneInput& input, absl::Time /*deadline*/) override {
    if (input.scene_id == kFailPrepare) {
      return MakeError(absl::StatusCode::kInvalidArgument, ErrorReason::kInvalidMap,
                       "scenes[0].map: does not parse");
    }
    hivt::MutexLock lock(&mu_);
    return std::make_unique<Prepared>(
        input.scene_id,
        serving::SceneCost{static_cast<int>(input.agents.size()), lanes_per_scene_});
  }

  absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<serving::PreparedScene>> scenes) override {
    if (gate_ != nullptr) gate_->WaitForNotification();
    std::vector<std::string> ids;
    std::vector<scene::SceneForecast> forecasts;
    for (const auto& prepared : scenes) {
      ids.push_back(static_cast<const Prepared&>(*prepared).scene_id);
      scene::SceneForecast forecast;
      forecast.scene_id = ids.back();
      forecast.timings = prepared->timings;
      forecasts.push_back(std::move(forecast));
    }
    absl::Duration model_time;
    absl::Status fail;
    {
      hivt::MutexLock lock(&mu_);
      batches_.push_back(ids);
      model_time = model_time_;
      fail = fail_batches_;
    }
    if (clock_ != nullptr) clock_->Advance(model_time);
    if (!fail.ok()) return fail;
    return forecasts;
  }

  // Each RunBatch advances the clock by this much (needs the FakeClock).
  void SetModelTime(absl::Duration duration) {
    hivt::MutexLock lock(&mu_);
    model_time_ = duration;
  }
  void SetLanesPerScene(int lanes) {
    hivt::MutexLock lock(&mu_);
    lanes_per_scene_ = lanes;
  }
  void FailBatchesWith(absl::Status status) {
    hivt::MutexLock lock(&mu_);
    fail_batches_ = std::move(status);
  }
  // RunBatch waits for this before it runs (threaded tests).
  void SetGate(hivt::Notification* gate) { gate_ = gate; }

  // The scene ids of every RunBatch so far, in call order.
  std::vector<std::vector<std::string>> Batches() {
    hivt::MutexLock lock(&mu_);
    return batches_;
  }

 private:
  struct Prepared final : serving::PreparedScene {
    Prepared(std::string id, serving::SceneCost scene_cost)
        : scene_id(std::move(id)), cost(scene_cost) {}
    serving::SceneCost Cost() const override { return cost; }
    std::string scene_id;
    serving::SceneCost cost;
  };

  serving::PredictorInfo info_;
  FakeClock* clock_;
  hivt::Notification* gate_ = nullptr;  // set before use, never changed while running
  hivt::Mutex mu_;                      // Guards the fields below.
  std::vector<std::vector<std::string>> batches_ ABSL_GUARDED_BY(mu_);
  absl::Duration model_time_ ABSL_GUARDED_BY(mu_) = absl::ZeroDuration();
  int lanes_per_scene_ ABSL_GUARDED_BY(mu_) = 0;
  absl::Status fail_batches_ ABSL_GUARDED_BY(mu_);
};

}  // namespace hivt::testing
