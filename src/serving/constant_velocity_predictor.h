// ConstantVelocityPredictor: the map-free baseline. Each forecastable agent keeps the velocity of
// its last half second; K > 1 adds a fixed fan of speed and yaw-rate variants.
#pragma once

#include "serving/predictor.h"

namespace hivt::serving {

// The baseline's name and kind, as GetModelInfo lists it and forecasts name it.
inline constexpr char kConstantVelocityName[] = "constant-velocity";
inline constexpr char kConstantVelocityKind[] = "constant_velocity";

// Mode r of the fan (most probable first): speed factor, yaw rate in rad per step, and the
// probability reported for it. For K < 6 the first K are returned, probabilities renormalised.
//   0: ×1.0, 0      1: ×1.0, +0.01   2: ×1.0, -0.01   3: ×0.6, 0   4: ×1.4, 0   5: ×0 (stop)
// Scales grow linearly with the step (0.3 + 0.05 k m along, 0.15 + 0.025 k m across).
// Velocity: displacement from the earliest valid state within the last 5 steps to now, per step;
// with a single observation, the input velocity if given, else zero. Stateless, thread-safe.
class ConstantVelocityPredictor final : public Predictor {
 public:
  ConstantVelocityPredictor();
  const PredictorInfo& Info() const override { return info_; }
  absl::StatusOr<std::unique_ptr<PreparedScene>> Prepare(const scene::SceneInput& scene,
                                                         absl::Time deadline) override;
  absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<PreparedScene>> scenes) override;

 private:
  PredictorInfo info_;
};

}  // namespace hivt::serving
