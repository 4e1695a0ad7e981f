#include "serving/hivt_predictor.h"

#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>

#include "common/error_reason.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "map/hd_map_store.h"
#include "map/region_cache.h"
#include "model/hivt_model.h"
#include "scene/batching.h"
#include "scene/decode.h"
#include "scene/preprocess.h"

namespace hivt::serving {
namespace {

double SecondsSince(absl::Time start) { return absl::ToDoubleSeconds(absl::Now() - start); }

// A scene after map lookup and preprocessing; holds the map it used alive until the forward.
class PreparedHivtScene final : public PreparedScene {
 public:
  SceneCost Cost() const override {
    return {static_cast<int>(encoded.num_nodes), static_cast<int>(encoded.lane_segments.size())};
  }
  scene::EncodedScene encoded;
  scene::MapSource map_source_used = scene::MapSource::kNone;
  std::string map_version;
  std::string fallback_reason;  // empty: the requested map was used
  std::shared_ptr<const void> map_keep_alive;
  // The last rung's input, should the model fail: the scene without its inline map (megabytes
  // the rung does not read). Forecast only on failure: a queued scene's full constant-velocity
  // answer would be ~1 MB.
  scene::SceneInput fallback_input;
};

scene::SceneInput WithoutInlineMap(const scene::SceneInput& scene) {
  scene::SceneInput copy;
  copy.scene_id = scene.scene_id;
  copy.city = scene.city;
  copy.map_source = scene.map_source;
  copy.agents = scene.agents;
  copy.hd_map_id = scene.hd_map_id;
  copy.horizon_steps = scene.horizon_steps;
  copy.num_modes = scene.num_modes;
  copy.predict = scene.predict;
  return copy;
}

// The lanes a scene gets: the map source used, its index, and why a requested one was skipped.
struct ResolvedMap {
  scene::MapSource source = scene::MapSource::kNone;
  const map::LaneIndex* lanes = nullptr;
  std::shared_ptr<const void> keep_alive;
  std::string version;
  std::string fallback_reason;
};

// The scene's inline map (parsed once, then cached by content) or the one the store holds.
absl::StatusOr<map::HdMapStore::Inserted> LookupHdMap(const scene::SceneInput& scene,
                                                      map::HdMapStore& store) {
  if (!scene.hd_map_json.empty()) return store.Insert(scene.hd_map_json, scene.hd_map_id);
  if (!scene.hd_map_id.empty()) {
    HIVT_ASSIGN_OR_RETURN(std::shared_ptr<const map::HdMap> map, store.Get(scene.hd_map_id));
    return map::HdMapStore::Inserted{scene.hd_map_id, std::move(map)};
  }
  return absl::NotFoundError("the scene carries no HD map");
}

std::string OsmVersion(const map::OsmRegion& region) {
  return absl::StrCat("osm:", region.city_code, "@", region.version,
                      " sha256:", region.source_sha256.substr(0, 12));
}

std::string Join(const std::string& a, const std::string& b) {
  return a.empty() ? b : absl::StrCat(a, "; ", b);
}

}  // namespace

absl::Status HivtPredictorOptions::Validate() const {
  HIVT_RETURN_IF_ERROR(model.Validate());
  if (weights_path.empty()) return absl::InvalidArgumentError("weights: a path is required");
  if (!(map_radius_m > 0.0)) return absl::InvalidArgumentError("map_radius_m: must be positive");
  if (!(osm_map_radius_m >= 0.0)) {
    return absl::InvalidArgumentError("osm_map_radius_m: must not be negative (0: map_radius_m)");
  }
  if (max_lane_segments_per_scene < 1) {
    return absl::InvalidArgumentError("limits.max_lane_segments_per_scene: must be at least 1");
  }
  if (model.map_radius != map_radius_m) {
    return absl::InvalidArgumentError(absl::StrCat(
        "config.map_radius (", model.map_radius, ") must equal the preprocessing map radius (",
        map_radius_m, "): the lane-actor pairs are cut at one radius (preprocessing.md 7.5)"));
  }
  return absl::OkStatus();
}

HivtPredictor::HivtPredictor(const HivtPredictorOptions& options, map::HdMapStore& hd_maps,
                             OsmRegionLookup osm_regions, ModelsBySource models, PredictorInfo info)
    : options_(options),
      hd_maps_(hd_maps),
      osm_regions_(std::move(osm_regions)),
      models_(std::move(models)),
      info_(std::move(info)) {}

HivtPredictor::~HivtPredictor() = default;

absl::StatusOr<std::unique_ptr<HivtPredictor>> HivtPredictor::Create(
    const HivtPredictorOptions& options, map::HdMapStore& hd_maps, OsmRegionLookup osm_regions) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  HIVT_ASSIGN_OR_RETURN(std::string weights_sha256, FileSha256Hex(options.weights_path));
  HIVT_ASSIGN_OR_RETURN(std::unique_ptr<model::HivtModel> hd_model,
                        model::HivtModel::Create(options.model, options.weights_path));
  ModelsBySource models;
  models[static_cast<size_t>(scene::MapSource::kHd)] = std::move(hd_model);
  // Per source: the config key, its weights and, once loaded, their digest for GetModelInfo.
  struct SourceWeights {
    scene::MapSource source;
    const char* key;
    const std::string& path;
  };
  std::vector<std::pair<std::string, std::string>> source_weights_info;
  const bool osm_radius_differs = options.OsmMapRadius() != options.map_radius_m;
  for (const SourceWeights& weights :
       {SourceWeights{scene::MapSource::kOsm, "osm_weights", options.osm_weights_path},
        SourceWeights{scene::MapSource::kNone, "no_map_weights", options.no_map_weights_path}}) {
    std::shared_ptr<const model::HivtModel>& slot = models[static_cast<size_t>(weights.source)];
    const bool own_radius = weights.source == scene::MapSource::kOsm && osm_radius_differs;
    const std::string& path = weights.path.empty() ? options.weights_path : weights.path;
    if (path == options.weights_path && !own_radius) {
      slot = models[static_cast<size_t>(scene::MapSource::kHd)];
      continue;
    }
    // The lane-actor pairs inside the model are cut at the radius its scenes were selected with.
    model::HivtOptions model_options = options.model;
    if (own_radius) model_options.map_radius = options.OsmMapRadius();
    absl::StatusOr<std::string> sha256 = FileSha256Hex(path);
    absl::StatusOr<std::unique_ptr<model::HivtModel>> model =
        sha256.ok() ? model::HivtModel::Create(model_options, path)
                    : absl::StatusOr<std::unique_ptr<model::HivtModel>>(sha256.status());
    if (!model.ok()) {
      return absl::Status(model.status().code(),
                          absl::StrCat(weights.key, ": ", model.status().message()));
    }
    slot = *std::move(model);
    if (path == options.weights_path) continue;  // the same weights at the OSM radius
    source_weights_info.emplace_back(weights.key, weights.path);
    source_weights_info.emplace_back(absl::StrCat(weights.key, "_sha256"), *std::move(sha256));
  }
  PredictorInfo info;
  info.name = options.name;
  info.version = options.version;
  info.kind = "hivt";
  info.device = options.model.device;
  info.trained = options.trained;
  info.weights_path = options.weights_path;
  info.weights_sha256 = std::move(weights_sha256);
  const model::HivtOptions& m = options.model;
  info.config = {{"embed_dim", absl::StrCat(m.embed_dim)},
                 {"historical_steps", absl::StrCat(m.historical_steps)},
                 {"future_steps", absl::StrCat(m.future_steps)},
                 {"num_modes", absl::StrCat(m.num_modes)},
                 {"num_heads", absl::StrCat(m.num_heads)},
                 {"num_temporal_layers", absl::StrCat(m.num_temporal_layers)},
                 {"num_global_layers", absl::StrCat(m.num_global_layers)},
                 {"local_radius", absl::StrCat(m.local_radius)},
                 {"map_radius", absl::StrCat(m.map_radius)},
                 {"parallel", m.parallel ? "true" : "false"},
                 {"class_input", m.class_input ? "true" : "false"},
                 {"intra_op_threads", absl::StrCat(m.intra_op_threads)}};
  info.config.insert(info.config.end(), source_weights_info.begin(), source_weights_info.end());
  info.preprocessing = {
      {"spec", "preprocessing.md 1.0"},
      {"origin_agent", "focal, else AV, else first agent observed now"},
      {"heading_source", "last distinct displacement, else input heading, else 0"},
      {"map_radius_m", absl::StrCat(options.map_radius_m)},
      {"osm_map_radius_m", absl::StrCat(options.OsmMapRadius())},
      {"class_input", m.class_input ? "true" : "false"},
      {"missing_map", options.on_missing_map == MissingMapPolicy::kFallback
                          ? "fallback HD -> OSM -> none"
                          : "FAILED_PRECONDITION"}};
  return std::unique_ptr<HivtPredictor>(new HivtPredictor(options, hd_maps, std::move(osm_regions),
                                                          std::move(models), std::move(info)));
}

absl::StatusOr<std::unique_ptr<PreparedScene>> HivtPredictor::Prepare(
    const scene::SceneInput& scene, absl::Time deadline) {
  const absl::Time start = absl::Now();
  ResolvedMap resolved;
  const bool wants_hd =
      scene.map_source == scene::MapSource::kHd || scene.map_source == scene::MapSource::kAuto;
  const bool wants_osm = scene.map_source != scene::MapSource::kNone;
  std::string missing;  // why the better rungs were not taken
  bool found = false;
  if (wants_hd) {
    absl::StatusOr<map::HdMapStore::Inserted> hd = LookupHdMap(scene, hd_maps_);
    if (hd.ok()) {
      resolved.source = scene::MapSource::kHd;
      resolved.lanes = &hd->map->index;
      resolved.keep_alive = hd->map;
      resolved.version = absl::StrCat("hd:", hd->map_id);
      found = true;
    } else if (hd.status().code() == absl::StatusCode::kInvalidArgument ||
               hd.status().code() == absl::StatusCode::kResourceExhausted) {
      return MakeError(
          hd.status().code(), ErrorReason::kInvalidMap,
          absl::StrCat("scene ", scene.scene_id, ": hd_map.av2_map_json: ", hd.status().message()));
    } else if (scene.map_source == scene::MapSource::kHd) {
      missing = absl::StrCat("HD map unavailable: ", hd.status().message());
    }
  }
  if (!found && wants_osm &&
      (scene.map_source != scene::MapSource::kHd ||
       options_.on_missing_map == MissingMapPolicy::kFallback)) {
    const absl::Time wait_until =
        options_.while_osm_loading == WhileOsmLoading::kWait ? deadline : absl::InfinitePast();
    absl::StatusOr<std::shared_ptr<const map::OsmRegion>> osm =
        osm_regions_ ? osm_regions_(scene.city, wait_until)
                     : absl::NotFoundError("no OSM regions are configured");
    if (osm.ok()) {
      resolved.source = scene::MapSource::kOsm;
      resolved.lanes = &(*osm)->index;
      resolved.version = OsmVersion(**osm);
      resolved.keep_alive = *osm;
      found = true;
    } else if (osm.status().code() == absl::StatusCode::kUnavailable &&
               options_.while_osm_loading != WhileOsmLoading::kFallback) {
      return MakeError(absl::StatusCode::kUnavailable, ErrorReason::kMapUnavailable,
                       absl::StrCat("scene ", scene.scene_id, ": ", osm.status().message()));
    } else if (scene.map_source == scene::MapSource::kOsm) {
      missing = Join(missing, absl::StrCat("OSM region unavailable: ", osm.status().message()));
    }
  }
  const bool requested_missing = !found && (scene.map_source == scene::MapSource::kHd ||
                                            scene.map_source == scene::MapSource::kOsm);
  if (requested_missing && options_.on_missing_map == MissingMapPolicy::kFailedPrecondition) {
    return MakeError(absl::StatusCode::kFailedPrecondition, ErrorReason::kMapUnavailable,
                     absl::StrCat("scene ", scene.scene_id, ": ", missing));
  }
  if (requested_missing || (found && resolved.source != scene.map_source &&
                            scene.map_source != scene::MapSource::kAuto)) {
    resolved.fallback_reason =
        absl::StrCat(missing, "; used ", std::string(scene::MapSourceName(resolved.source)));
  }
  const double map_lookup_s = SecondsSince(start);

  const absl::Time features_start = absl::Now();
  scene::PreprocessOptions preprocess;
  preprocess.map_radius_m =
      resolved.source == scene::MapSource::kOsm ? options_.OsmMapRadius() : options_.map_radius_m;
  HIVT_ASSIGN_OR_RETURN(scene::EncodedScene encoded,
                        scene::PreprocessScene(scene, resolved.lanes, preprocess));
  if (encoded.lane_segments.size() > static_cast<size_t>(options_.max_lane_segments_per_scene)) {
    return MakeError(absl::StatusCode::kInvalidArgument, ErrorReason::kInvalidMap,
                     absl::StrCat("scene ", scene.scene_id, ": ", encoded.lane_segments.size(),
                                  " lane segments within ", preprocess.map_radius_m,
                                  " m exceed limits.max_lane_segments_per_scene (",
                                  options_.max_lane_segments_per_scene, ")"));
  }
  auto prepared = std::make_unique<PreparedHivtScene>();
  prepared->encoded = std::move(encoded);
  prepared->map_source_used = resolved.source;
  prepared->map_version = std::move(resolved.version);
  prepared->fallback_reason = std::move(resolved.fallback_reason);
  prepared->map_keep_alive = std::move(resolved.keep_alive);
  prepared->fallback_input = WithoutInlineMap(scene);
  prepared->timings.map_lookup_s = map_lookup_s;
  prepared->timings.preprocess_s = SecondsSince(features_start);
  return prepared;
}

absl::StatusOr<std::vector<scene::SceneForecast>> HivtPredictor::RunBatch(
    std::vector<std::unique_ptr<PreparedScene>> scenes) {
  absl::StatusOr<std::vector<scene::SceneForecast>> forecasts = RunModels(scenes);
  if (forecasts.ok()) return forecasts;
  if (options_.on_missing_map != MissingMapPolicy::kFallback) {
    return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                     absl::StrCat("HiVT could not forecast: ", forecasts.status().message()));
  }
  return RunConstantVelocity(scenes, forecasts.status());
}

// One forward per model: the batch's scenes grouped by the model of their map source, answered in
// the batch's order.
absl::StatusOr<std::vector<scene::SceneForecast>> HivtPredictor::RunModels(
    std::vector<std::unique_ptr<PreparedScene>>& scenes) {
  std::vector<scene::SceneForecast> forecasts(scenes.size());
  std::vector<bool> done(scenes.size(), false);
  for (size_t first = 0; first < scenes.size(); ++first) {
    if (done[first]) continue;
    const auto model_of = [this](const PreparedScene& prepared) {
      // Only scenes from this predictor's Prepare reach here.
      const auto source = static_cast<const PreparedHivtScene&>(prepared).map_source_used;
      return models_[static_cast<size_t>(source)].get();
    };
    const model::HivtModel* model = model_of(*scenes[first]);
    std::vector<size_t> members;
    std::vector<PreparedScene*> group;
    for (size_t i = first; i < scenes.size(); ++i) {
      if (!done[i] && model_of(*scenes[i]) == model) {
        members.push_back(i);
        group.push_back(scenes[i].get());
        done[i] = true;
      }
    }
    HIVT_ASSIGN_OR_RETURN(std::vector<scene::SceneForecast> answered,
                          RunModel(*model, std::move(group)));
    for (size_t j = 0; j < members.size(); ++j) forecasts[members[j]] = std::move(answered[j]);
  }
  return forecasts;
}

absl::StatusOr<std::vector<scene::SceneForecast>> HivtPredictor::RunModel(
    const model::HivtModel& model, std::vector<PreparedScene*> scenes) {
  std::vector<scene::EncodedScene> encoded;
  encoded.reserve(scenes.size());
  std::vector<int> lane_segments;
  lane_segments.reserve(scenes.size());
  for (PreparedScene* prepared : scenes) {
    lane_segments.push_back(prepared->Cost().lane_segments);
    encoded.push_back(std::move(static_cast<PreparedHivtScene&>(*prepared).encoded));
  }
  const absl::Time model_start = absl::Now();
  HIVT_ASSIGN_OR_RETURN(scene::SceneBatch batch, scene::CollateScenes(encoded));
  HIVT_ASSIGN_OR_RETURN(model::HivtOutput output, model.Forward(batch.input));
  if (!output.y_hat.isfinite().all().item<bool>() || !output.pi.isfinite().all().item<bool>()) {
    return absl::InternalError("the forward produced non-finite values");
  }
  const double model_s = SecondsSince(model_start);
  const absl::Time decode_start = absl::Now();
  HIVT_ASSIGN_OR_RETURN(std::vector<scene::SceneForecast> forecasts,
                        scene::DecodeBatch(batch, output.y_hat, output.pi));
  const double postprocess_s = SecondsSince(decode_start);
  for (size_t i = 0; i < forecasts.size(); ++i) {
    const auto& prepared = static_cast<const PreparedHivtScene&>(*scenes[i]);
    scene::SceneForecast& forecast = forecasts[i];
    forecast.map_source_used = prepared.map_source_used;
    forecast.map_version = prepared.map_version;
    forecast.lane_segments = lane_segments[i];
    forecast.fallback = !prepared.fallback_reason.empty();
    forecast.fallback_reason = prepared.fallback_reason;
    forecast.timings = prepared.timings;
    forecast.timings.model_s = model_s;
    forecast.timings.postprocess_s = postprocess_s;
  }
  return forecasts;
}

absl::StatusOr<std::vector<scene::SceneForecast>> HivtPredictor::RunConstantVelocity(
    std::vector<std::unique_ptr<PreparedScene>>& scenes, const absl::Status& model_error) {
  std::vector<std::unique_ptr<PreparedScene>> fallback;
  fallback.reserve(scenes.size());
  for (std::unique_ptr<PreparedScene>& prepared : scenes) {
    HIVT_ASSIGN_OR_RETURN(
        std::unique_ptr<PreparedScene> constant_velocity,
        constant_velocity_.Prepare(static_cast<PreparedHivtScene&>(*prepared).fallback_input,
                                   absl::InfiniteFuture()));
    fallback.push_back(std::move(constant_velocity));
  }
  HIVT_ASSIGN_OR_RETURN(std::vector<scene::SceneForecast> forecasts,
                        constant_velocity_.RunBatch(std::move(fallback)));
  const std::string reason =
      absl::StrCat("HiVT could not forecast (", model_error.message(), "); used constant velocity");
  for (size_t i = 0; i < forecasts.size(); ++i) {
    const PreparedScene& prepared = *scenes[i];
    scene::SceneForecast& forecast = forecasts[i];
    forecast.map_source_used = scene::MapSource::kNone;
    forecast.fallback = true;
    forecast.fallback_reason = reason;
    const double model_s = forecast.timings.model_s;
    forecast.timings = prepared.timings;
    forecast.timings.model_s = model_s;
  }
  return forecasts;
}

}  // namespace hivt::serving
