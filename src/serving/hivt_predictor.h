// HivtPredictor: HiVT behind the Predictor interface. Prepare resolves the scene's map (HD store,
// OSM region or none; the fallback ladder when the requested one is missing) and builds the
// scene's tensors; RunBatch collates prepared scenes into one forward and decodes the forecasts
// back to the city frame. When the forward fails or a scene's output is not finite (corrupt
// weights, a device error, a scene beyond float32), the ladder's last rung answers those scenes
// with constant velocity; the other scenes of the batch keep their HiVT forecasts.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "model/hivt_options.h"
#include "serving/constant_velocity_predictor.h"
#include "serving/predictor.h"

namespace hivt::map {
class HdMapStore;
struct OsmRegion;
}  // namespace hivt::map
namespace hivt::model {
class HivtModel;
}  // namespace hivt::model

namespace hivt::serving {

// What happens when the scene's requested map cannot be had, or the model cannot answer.
enum class MissingMapPolicy {
  kFallback,            // next rung: HD -> OSM -> no map -> constant velocity; flagged
  kFailedPrecondition,  // FAILED_PRECONDITION naming the missing map (a failed forward: INTERNAL)
};

// What a scene asking for OSM gets while its city's region is still loading.
enum class WhileOsmLoading {
  kWait,         // wait for the load until the request's deadline, then UNAVAILABLE
  kUnavailable,  // UNAVAILABLE at once (retriable)
  kFallback,     // the next rung at once (no map), flagged
};

struct HivtPredictorOptions {
  std::string name = "hivt";
  std::string version = "0";
  std::string weights_path;  // official-format state_dict (torch.save of a dict)
  // Weights (same architecture) for the scenes that end up with an OSM map or with none, each
  // trained on its map source's lane features; empty: weights_path serves those scenes too.
  std::string osm_weights_path;
  std::string no_map_weights_path;
  bool trained = false;         // false: fixture or random weights, forecasts are noise
  model::HivtOptions model;     // architecture, radii, class input, device, threads
  double map_radius_m = 100.0;  // lane selection radius; the model's map_radius must match
  // Receptive field of the scenes that use an OSM map (spec osm_map.md: 100-125 m; the sparser
  // OSM features gain from the wider field); 0: map_radius_m.
  double osm_map_radius_m = 0.0;
  double OsmMapRadius() const { return osm_map_radius_m > 0.0 ? osm_map_radius_m : map_radius_m; }
  // Lane segments one scene may bring into the model (limits.max_lane_segments_per_scene): the
  // lane-actor pairs grow with segments x agents. OSM at 1.5 m gives ~2 000-6 000 within 100 m.
  int max_lane_segments_per_scene = 16384;
  MissingMapPolicy on_missing_map = MissingMapPolicy::kFallback;
  WhileOsmLoading while_osm_loading = WhileOsmLoading::kWait;
  absl::Status Validate() const;
};

// The ready OSM region of a city, waiting for a load in progress until `deadline`: NOT_FOUND
// without a configured region, FAILED_PRECONDITION when it failed to load, UNAVAILABLE while it
// is still loading (map::RegionCache::Get). The shared pointer keeps the region alive for the
// request even if the cache evicts or reloads it.
using OsmRegionLookup = std::function<absl::StatusOr<std::shared_ptr<const map::OsmRegion>>(
    scene::City city, absl::Time deadline)>;

// Thread-safe: Prepare runs on any thread, RunBatch may run concurrently (the model only reads
// its weights).
class HivtPredictor final : public Predictor {
 public:
  // Loads the weights; fails naming every missing, unexpected or mis-shaped parameter.
  // `hd_maps` must outlive the predictor; `osm_regions` may be empty (no OSM regions).
  static absl::StatusOr<std::unique_ptr<HivtPredictor>> Create(const HivtPredictorOptions& options,
                                                               map::HdMapStore& hd_maps,
                                                               OsmRegionLookup osm_regions);
  ~HivtPredictor() override;

  const PredictorInfo& Info() const override { return info_; }
  absl::StatusOr<std::unique_ptr<PreparedScene>> Prepare(const scene::SceneInput& scene,
                                                         absl::Time deadline) override;
  absl::StatusOr<std::vector<scene::SceneForecast>> RunBatch(
      std::vector<std::unique_ptr<PreparedScene>> scenes) override;
  // One forward of each distinct loaded model on a small synthetic scene (four straight tracks,
  // a few in-memory lanes for map models; no map is loaded). INTERNAL naming the model when a
  // forward fails or its output is not finite.
  absl::Status WarmUp() override;

 private:
  // The model for each map source used (HD, OSM, none); sources whose weights are the same
  // file share one model.
  using ModelsBySource = std::array<std::shared_ptr<const model::HivtModel>, 3>;

  HivtPredictor(const HivtPredictorOptions& options, map::HdMapStore& hd_maps,
                OsmRegionLookup osm_regions, ModelsBySource models, PredictorInfo info);

  const HivtPredictorOptions options_;
  map::HdMapStore& hd_maps_;
  const OsmRegionLookup osm_regions_;
  // One result per scene, in order.
  std::vector<absl::StatusOr<scene::SceneForecast>> RunModels(
      std::vector<std::unique_ptr<PreparedScene>>& scenes);
  absl::StatusOr<std::vector<absl::StatusOr<scene::SceneForecast>>> RunModel(
      const model::HivtModel& model, std::vector<PreparedScene*> scenes);
  // Replaces the failed results (scene indices `failed`) by constant-velocity forecasts flagged
  // fallback, each naming its scene's error.
  absl::Status RunConstantVelocity(std::vector<std::unique_ptr<PreparedScene>>& scenes,
                                   const std::vector<size_t>& failed,
                                   std::vector<absl::StatusOr<scene::SceneForecast>>& results);

  const ModelsBySource models_;
  const PredictorInfo info_;
  ConstantVelocityPredictor constant_velocity_;
};

}  // namespace hivt::serving
