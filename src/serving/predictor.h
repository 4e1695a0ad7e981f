// Predictor: the one interface every forecasting model implements (constant velocity, HiVT).
// It has a CPU half (Prepare: map lookup and features for one scene, on any thread) and a device
// half (RunBatch: one forward over prepared scenes from any number of requests), so that a
// batcher can group scenes across requests. The RPC layer never sees which model answers.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/time/time.h>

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
  std::vector<scene::MapSource> map_sources;  // the map sources whose scenes it serves
};

// What a scene costs in a batch: the batcher's limits are in these units.
struct SceneCost {
  int agents = 0;         // model nodes
  int lane_segments = 0;  // map vectors
};

// A scene after the CPU half, owned by whoever runs the batch. Each predictor subclasses it.
class PreparedScene {
 public:
  virtual ~PreparedScene() = default;
  virtual SceneCost Cost() const = 0;
  // Scenes of one batch share a key: the model that runs them (a predictor with several models
  // gives each its own key), so a batch is one forward of one model.
  virtual int ModelKey() const { return 0; }
  scene::StageTimings timings;  // map lookup and preprocessing, filled by Prepare
};

// Implementations are thread-safe: Prepare may run on many threads while RunBatch runs.
class Predictor {
 public:
  virtual ~Predictor() = default;
  // The default model: the one a response names unless its first scene used another.
  virtual const PredictorInfo& Info() const = 0;
  // Every model that may answer (GetModelInfo lists them).
  virtual std::vector<const PredictorInfo*> Models() const { return {&Info()}; }

  // Map lookup and features for one validated scene (scene::ValidateScene passed). `deadline`
  // is the request's (wall clock): how long a map that is still loading may be waited for.
  virtual absl::StatusOr<std::unique_ptr<PreparedScene>> Prepare(const scene::SceneInput& scene,
                                                                 absl::Time deadline) = 0;

  // Forecasts scenes prepared by this predictor; one forecast per scene, in order. Fills the
  // model and postprocess timings; keeps those of Prepare.
  virtual absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<PreparedScene>> scenes) = 0;

  // Readies the model before the server reports SERVING (e.g. one forward of each loaded model on
  // a synthetic scene, so that the first caller does not pay for lazy initialisation). An error
  // means the model cannot answer.
  virtual absl::Status WarmUp() { return absl::OkStatus(); }

  // Prepare every scene (no deadline), then one RunBatch.
  absl::StatusOr<std::vector<scene::SceneForecast>> Predict(
      const std::vector<scene::SceneInput>& scenes);
};

}  // namespace hivt::serving
