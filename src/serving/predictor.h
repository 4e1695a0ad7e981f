// Predictor: the one interface every forecasting model implements (constant velocity, HiVT).
// The RPC layer never sees which one answers; it only translates and delegates.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <absl/status/statusor.h>

#include "scene/scene_input.h"

namespace hivt::serving {

struct PredictorInfo {
  std::string name;
  std::string version;
  std::string kind;    // "constant_velocity" or "hivt"
  std::string device;  // "cpu", "cuda:0"
  bool trained = false;
  std::vector<std::pair<std::string, std::string>> config;
  std::vector<std::pair<std::string, std::string>> preprocessing;
  std::string weights_path;
  std::string weights_sha256;
};

// Implementations are thread-safe: several workers may call Predict at once.
class Predictor {
 public:
  virtual ~Predictor() = default;
  virtual const PredictorInfo& Info() const = 0;
  // Forecasts validated scenes (scene::ValidateScenes passed); one forecast per scene, in order.
  virtual absl::StatusOr<std::vector<scene::SceneForecast>> Predict(
      const std::vector<scene::SceneInput>& scenes) = 0;
};

}  // namespace hivt::serving
