// HivtPredictor: HiVT behind the Predictor interface. Prepare resolves the scene's map through the
// MapResolver and builds the scene's tensors at the receptive field of the model that serves the
// map source used; RunBatch runs each model on its scenes and decodes the forecasts back to the
// city frame. When a forward fails or a scene's output is not finite (corrupt weights, a device
// error, a scene beyond float32), `on_model_failure` decides: constant velocity answers those
// scenes, flagged, or the batch fails INTERNAL; the other scenes keep their HiVT forecasts.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "model/model_card.h"
#include "serving/constant_velocity_predictor.h"
#include "serving/map_resolver.h"
#include "serving/predictor.h"

namespace hivt::model {
class HivtModel;
}  // namespace hivt::model

namespace hivt::serving {

// Where the model for one map source comes from.
struct ModelSource {
  std::filesystem::path dir;  // a model directory: card.json + weights.pt (docs/model-card.md)
  // The deprecated predictor keys (weights, model.*, name, version, trained, radii) describe a
  // model in the config instead: the card they state and its weights file. Set: `dir` is unused.
  std::optional<model::ModelCard> stated_card;
  std::filesystem::path stated_weights;
};

enum class OnModelFailure {
  kConstantVelocity,  // the failed scenes get constant velocity, flagged fallback
  kFail,              // the batch's calls fail INTERNAL naming the error
};

struct HivtPredictorOptions {
  // The model of each map source a scene ends up with (predictor.models); osm, none and lanelet2
  // left out: the hd model serves those scenes too, at its own receptive field.
  ModelSource hd;
  std::optional<ModelSource> osm;
  std::optional<ModelSource> none;
  std::optional<ModelSource> lanelet2;
  std::string device = "cpu";  // "cpu", "cuda" or "cuda:<index>"
  OnModelFailure on_model_failure = OnModelFailure::kConstantVelocity;
  // Lane segments one scene may bring into the model (limits.max_lane_segments_per_scene): the
  // lane-actor pairs grow with segments x agents. OSM at 1.5 m gives ~2 000-6 000 within 100 m.
  int max_lane_segments_per_scene = 16384;
  absl::Status Validate() const;
};

// Thread-safe: Prepare runs on any thread, RunBatch may run concurrently (the models only read
// their weights).
class HivtPredictor final : public Predictor {
 public:
  // Opens each model directory (or the stated card) and loads its weights; fails naming the map
  // source, the file and every missing, unexpected or mis-shaped parameter, or a card that does
  // not fit preprocessing (history steps). `maps` must outlive the predictor.
  static absl::StatusOr<std::unique_ptr<HivtPredictor>> Create(const HivtPredictorOptions& options,
                                                               const MapResolver& maps);
  ~HivtPredictor() override;

  // The hd model's: the default, named by responses whose first scene it serves.
  const PredictorInfo& Info() const override { return infos_.front(); }
  // Every distinct loaded model (with the map sources it serves), then constant velocity when it
  // answers model failures.
  std::vector<const PredictorInfo*> Models() const override;
  absl::StatusOr<std::unique_ptr<PreparedScene>> Prepare(const scene::SceneInput& scene,
                                                         absl::Time deadline) override;
  absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<PreparedScene>> scenes) override;
  // One forward of each distinct loaded model on a small synthetic scene (four straight tracks,
  // a few in-memory lanes for map models; no map is loaded). INTERNAL naming the model when a
  // forward fails or its output is not finite.
  absl::Status WarmUp() override;

  struct LoadedModel;

 private:
  HivtPredictor(const HivtPredictorOptions& options, const MapResolver& maps,
                std::vector<std::shared_ptr<const LoadedModel>> models,
                std::vector<PredictorInfo> infos);

  // The model serving scenes whose map source used is `source` (kHd, kOsm, kNone, kLanelet2).
  const LoadedModel& ModelFor(scene::MapSource source) const;
  // Forecasts of one model's scenes, one result per scene, in order.
  std::vector<absl::StatusOr<scene::SceneForecast>> RunModel(
      const LoadedModel& model, std::vector<std::unique_ptr<PreparedScene>>& scenes);
  // Replaces the failed results (scene indices `failed`) by constant-velocity forecasts flagged
  // fallback, each naming its scene's error.
  absl::Status RunConstantVelocity(std::vector<std::unique_ptr<PreparedScene>>& scenes,
                                   const std::vector<size_t>& failed,
                                   std::vector<absl::StatusOr<scene::SceneForecast>>& results);

  const HivtPredictorOptions options_;
  const MapResolver& maps_;
  // Distinct models, the hd one first; a model's index is its scenes' ModelKey.
  const std::vector<std::shared_ptr<const LoadedModel>> models_;
  const std::vector<PredictorInfo> infos_;  // one per model, in the same order
  ConstantVelocityPredictor constant_velocity_;
};

}  // namespace hivt::serving
