#include "serving/hivt_predictor.h"

#include <algorithm>
#include <exception>
#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/strings/strip.h>
#include <absl/time/clock.h>

#include "common/error_reason.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "map/hd_map_store.h"
#include "map/lane_index.h"
#include "map/lane_polyline.h"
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

// A status message without the "<reason>: " prefix MakeError gave it.
absl::string_view Detail(const absl::Status& status) {
  return absl::StripPrefix(status.message(), absl::StrCat(ErrorReasonName(ReasonOf(status)), ": "));
}

// The scene field (relative to the scene) that names the map a scene brings or asks for.
std::string MapField(const scene::SceneInput& scene, scene::MapSource source) {
  if (source == scene::MapSource::kHd) {
    return scene.hd_map_json.empty() ? "hd_map.log_map_id" : "hd_map.av2_map_json";
  }
  return "map_source";
}

// The warm-up scene: four vehicles 3.5 m apart driving east at 10 m/s for 5 s, the first focal;
// with lanes, one straight lane under each of them.
scene::SceneInput WarmUpScene() {
  scene::SceneInput scene;
  scene.scene_id = "warm-up";
  scene.map_source = scene::MapSource::kNone;
  for (int a = 0; a < 4; ++a) {
    scene::AgentInput agent;
    agent.track_id = absl::StrCat("warm-up-", a);
    agent.object_type = scene::ObjectType::kVehicle;
    agent.role = a == 0 ? scene::AgentRole::kFocal : scene::AgentRole::kOther;
    for (int t = 0; t < scene::kHistorySteps; ++t) {
      scene::AgentState state;
      state.valid = true;
      state.x_m = 1.0 * t + 2.0 * a;
      state.y_m = 3.5 * a;
      agent.history.push_back(state);
    }
    scene.agents.push_back(std::move(agent));
  }
  return scene;
}

absl::StatusOr<map::LaneIndex> WarmUpLanes() {
  std::vector<map::LanePolyline> lanes;
  for (int a = 0; a < 4; ++a) {
    map::LanePolyline lane;
    lane.id = a + 1;
    for (int k = 0; k < 10; ++k) lane.points_city_m.push_back({-20.0 + 10.0 * k, 3.5 * a});
    lane.segment_is_intersection.assign(lane.points_city_m.size() - 1, 0);
    lanes.push_back(std::move(lane));
  }
  return map::LaneIndex::Build(lanes);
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
          absl::StrCat(MapField(scene, scene::MapSource::kHd), ": ", Detail(hd.status())));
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
                       absl::StrCat("map_source: ", Detail(osm.status())));
    } else if (scene.map_source == scene::MapSource::kOsm) {
      missing = Join(missing, absl::StrCat("OSM region unavailable: ", osm.status().message()));
    }
  }
  const bool requested_missing = !found && (scene.map_source == scene::MapSource::kHd ||
                                            scene.map_source == scene::MapSource::kOsm);
  if (requested_missing && options_.on_missing_map == MissingMapPolicy::kFailedPrecondition) {
    return MakeError(
        absl::StatusCode::kFailedPrecondition, ErrorReason::kMapUnavailable,
        absl::StrCat(scene.map_source == scene::MapSource::kHd ? "hd_map" : "map_source", ": ",
                     missing));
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
  preprocess.max_lane_segments = options_.max_lane_segments_per_scene;
  preprocess.map_field = MapField(scene, resolved.source);
  HIVT_ASSIGN_OR_RETURN(scene::EncodedScene encoded,
                        scene::PreprocessScene(scene, resolved.lanes, preprocess));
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
  std::vector<absl::StatusOr<scene::SceneForecast>> results = RunModels(scenes);
  std::vector<size_t> failed;
  for (size_t i = 0; i < results.size(); ++i) {
    if (!results[i].ok()) failed.push_back(i);
  }
  if (!failed.empty()) {
    if (options_.on_missing_map != MissingMapPolicy::kFallback) {
      return MakeError(
          absl::StatusCode::kInternal, ErrorReason::kInternal,
          absl::StrCat("HiVT could not forecast: ", Detail(results[failed.front()].status())));
    }
    HIVT_RETURN_IF_ERROR(RunConstantVelocity(scenes, failed, results));
  }
  std::vector<scene::SceneForecast> forecasts;
  forecasts.reserve(results.size());
  for (absl::StatusOr<scene::SceneForecast>& result : results) {
    forecasts.push_back(*std::move(result));
  }
  return forecasts;
}

// One forward per model: the batch's scenes grouped by the model of their map source, answered in
// the batch's order. A forward that fails fails the scenes of its group; a scene whose output is
// not finite fails alone (scenes share no edge, so the others' outputs stand).
std::vector<absl::StatusOr<scene::SceneForecast>> HivtPredictor::RunModels(
    std::vector<std::unique_ptr<PreparedScene>>& scenes) {
  std::vector<absl::StatusOr<scene::SceneForecast>> results(
      scenes.size(), absl::InternalError("scene not forecast"));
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
    absl::StatusOr<std::vector<absl::StatusOr<scene::SceneForecast>>> answered =
        RunModel(*model, std::move(group));
    for (size_t j = 0; j < members.size(); ++j) {
      results[members[j]] = answered.ok() ? std::move((*answered)[j])
                                          : absl::StatusOr<scene::SceneForecast>(answered.status());
    }
  }
  return results;
}

absl::StatusOr<std::vector<absl::StatusOr<scene::SceneForecast>>> HivtPredictor::RunModel(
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
  const double model_s = SecondsSince(model_start);
  const absl::Time decode_start = absl::Now();
  // Decoding checks each scene's slice of the output for non-finite values.
  HIVT_ASSIGN_OR_RETURN(std::vector<absl::StatusOr<scene::SceneForecast>> forecasts,
                        scene::DecodeEachScene(batch, output.y_hat, output.pi));
  const double postprocess_s = SecondsSince(decode_start);
  for (size_t i = 0; i < forecasts.size(); ++i) {
    if (!forecasts[i].ok()) continue;
    const auto& prepared = static_cast<const PreparedHivtScene&>(*scenes[i]);
    scene::SceneForecast& forecast = *forecasts[i];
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

absl::Status HivtPredictor::RunConstantVelocity(
    std::vector<std::unique_ptr<PreparedScene>>& scenes, const std::vector<size_t>& failed,
    std::vector<absl::StatusOr<scene::SceneForecast>>& results) {
  std::vector<std::unique_ptr<PreparedScene>> fallback;
  fallback.reserve(failed.size());
  for (const size_t i : failed) {
    HIVT_ASSIGN_OR_RETURN(
        std::unique_ptr<PreparedScene> constant_velocity,
        constant_velocity_.Prepare(static_cast<PreparedHivtScene&>(*scenes[i]).fallback_input,
                                   absl::InfiniteFuture()));
    fallback.push_back(std::move(constant_velocity));
  }
  HIVT_ASSIGN_OR_RETURN(std::vector<scene::SceneForecast> forecasts,
                        constant_velocity_.RunBatch(std::move(fallback)));
  for (size_t j = 0; j < failed.size(); ++j) {
    const size_t i = failed[j];
    const PreparedScene& prepared = *scenes[i];
    scene::SceneForecast& forecast = forecasts[j];
    forecast.map_source_used = scene::MapSource::kNone;
    forecast.fallback = true;
    forecast.fallback_reason = absl::StrCat(
        "HiVT could not forecast (", Detail(results[i].status()), "); used constant velocity");
    const double model_s = forecast.timings.model_s;
    forecast.timings = prepared.timings;
    forecast.timings.model_s = model_s;
    results[i] = std::move(forecast);
  }
  return absl::OkStatus();
}

absl::Status HivtPredictor::WarmUp() {
  try {
    const scene::SceneInput scene = WarmUpScene();
    HIVT_ASSIGN_OR_RETURN(const map::LaneIndex lanes, WarmUpLanes());
    std::vector<const model::HivtModel*> warmed;
    for (size_t source = 0; source < models_.size(); ++source) {
      const model::HivtModel* model = models_[source].get();
      if (model == nullptr || std::find(warmed.begin(), warmed.end(), model) != warmed.end()) {
        continue;
      }
      warmed.push_back(model);
      const auto map_source = static_cast<scene::MapSource>(source);
      scene::PreprocessOptions preprocess;
      preprocess.map_radius_m =
          map_source == scene::MapSource::kOsm ? options_.OsmMapRadius() : options_.map_radius_m;
      const auto failure = [&](const absl::Status& status) {
        return MakeError(
            absl::StatusCode::kInternal, ErrorReason::kInternal,
            absl::StrCat("warm-up forward of the model for map source ",
                         std::string(scene::MapSourceName(map_source)), ": ", Detail(status)));
      };
      // A model first used for scenes without a map sees none; the others see a few lanes.
      absl::StatusOr<scene::EncodedScene> encoded = scene::PreprocessScene(
          scene, map_source == scene::MapSource::kNone ? nullptr : &lanes, preprocess);
      if (!encoded.ok()) return failure(encoded.status());
      std::vector<scene::EncodedScene> one;
      one.push_back(*std::move(encoded));
      absl::StatusOr<scene::SceneBatch> batch = scene::CollateScenes(one);
      if (!batch.ok()) return failure(batch.status());
      absl::StatusOr<model::HivtOutput> output = model->Forward(batch->input);
      if (!output.ok()) return failure(output.status());
      absl::StatusOr<std::vector<absl::StatusOr<scene::SceneForecast>>> decoded =
          scene::DecodeEachScene(*batch, output->y_hat, output->pi);
      if (!decoded.ok()) return failure(decoded.status());
      if (!decoded->front().ok()) return failure(decoded->front().status());
    }
    return absl::OkStatus();
  } catch (const std::exception& e) {
    return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                     absl::StrCat("warm-up forward: ", e.what()));
  }
}

}  // namespace hivt::serving
