#include "serving/hivt_predictor.h"

#include <algorithm>
#include <exception>
#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>
#include <absl/types/span.h>

#include "common/error_reason.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "map/lane_index.h"
#include "map/lane_polyline.h"
#include "model/hivt_model.h"
#include "scene/decode.h"
#include "scene/preprocess.h"

namespace hivt::serving {

// One loaded model: its card (from its directory, or stated by the deprecated config keys), its
// weights and the map sources whose scenes it serves.
struct HivtPredictor::LoadedModel {
  std::shared_ptr<const model::HivtModel> model;
  model::ModelCard card;
  std::filesystem::path weights;
  std::string weights_sha256;
  int key = 0;  // PreparedScene::ModelKey of its scenes: its index in models_
  std::vector<scene::MapSource> sources;
  scene::ModelRef Ref() const { return {card.name, card.version, card.trained}; }
};

namespace {

double SecondsSince(absl::Time start) { return absl::ToDoubleSeconds(absl::Now() - start); }

// A scene after map lookup and preprocessing; holds the map it used alive until the forward.
class PreparedHivtScene final : public PreparedScene {
 public:
  SceneCost Cost() const override {
    return {static_cast<int>(encoded.num_nodes), static_cast<int>(encoded.lane_segments.size())};
  }
  int ModelKey() const override { return model_key; }
  int model_key = 0;
  scene::EncodedScene encoded;
  scene::MapSource map_source_used = scene::MapSource::kNone;
  std::string map_version;
  scene::MapUsed map_used;
  std::string fallback_reason;  // empty: the requested map was used
  std::shared_ptr<const void> map_keep_alive;
  // The last rung's input, should the model fail: the scene without its inline map (megabytes
  // the rung does not read). Forecast only on failure: a queued scene's full constant-velocity
  // answer would be ~1 MB.
  scene::SceneInput fallback_input;
};

// Field by field: a whole copy would first copy the inline map's megabytes, on every Prepare.
scene::SceneInput WithoutInlineMap(const scene::SceneInput& scene) {
  scene::SceneInput copy;
  copy.scene_id = scene.scene_id;
  copy.city = scene.city;
  copy.map_source = scene.map_source;
  copy.agents = scene.agents;
  copy.hd_map_id = scene.hd_map_id;
  copy.hd_map_content_id = scene.hd_map_content_id;
  copy.hd_map_pinned = scene.hd_map_pinned;
  copy.hd_map_pinned_id = scene.hd_map_pinned_id;
  copy.region = scene.region;
  copy.lanelet2_name = scene.lanelet2_name;
  copy.lanelet2_content_id = scene.lanelet2_content_id;
  copy.frame = scene.frame;
  copy.horizon_steps = scene.horizon_steps;
  copy.num_modes = scene.num_modes;
  copy.predict = scene.predict;
  return copy;
}

const char* SourceKey(scene::MapSource source) {
  switch (source) {
    case scene::MapSource::kHd:
      return "hd";
    case scene::MapSource::kOsm:
      return "osm";
    case scene::MapSource::kLanelet2:
      return "lanelet2";
    default:
      return "none";
  }
}

// A model's card and weights: opened from its directory, or as the deprecated keys state them.
absl::StatusOr<model::ModelDirectory> OpenModelSource(const ModelSource& source) {
  if (!source.stated_card) return model::OpenModelDirectory(source.dir);
  model::ModelDirectory stated;
  stated.card = *source.stated_card;
  stated.weights = source.stated_weights;
  HIVT_ASSIGN_OR_RETURN(stated.weights_sha256, FileSha256Hex(source.stated_weights));
  return stated;
}

// What preprocessing produces must be what the model was trained on.
absl::Status CheckFitsPreprocessing(const model::ModelCard& card) {
  if (card.model.historical_steps != scene::kHistorySteps) {
    return absl::FailedPreconditionError(
        absl::StrCat("model.historical_steps is ", card.model.historical_steps,
                     ", preprocessing gives ", scene::kHistorySteps, " steps"));
  }
  if (card.model.future_steps < scene::kFutureSteps) {
    return absl::FailedPreconditionError(
        absl::StrCat("model.future_steps is ", card.model.future_steps, ", scenes may ask for ",
                     scene::kFutureSteps));
  }
  if (card.model.num_modes < scene::kMaxModes) {
    return absl::FailedPreconditionError(absl::StrCat("model.num_modes is ", card.model.num_modes,
                                                      ", scenes may ask for ", scene::kMaxModes));
  }
  return absl::OkStatus();
}

PredictorInfo DescribeModel(const HivtPredictor::LoadedModel& loaded, const std::string& device) {
  PredictorInfo info;
  info.name = loaded.card.name;
  info.version = loaded.card.version;
  info.kind = "hivt";
  info.device = device;
  info.trained = loaded.card.trained;
  info.weights_path = loaded.weights.string();
  info.weights_sha256 = loaded.weights_sha256;
  for (const scene::MapSource source : loaded.sources) info.map_sources.push_back(source);
  const model::HivtOptions& m = loaded.card.model;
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
                 {"trained_for_map_source", loaded.card.map_source},
                 {"commit", loaded.card.commit}};
  info.preprocessing = {
      {"spec", "docs/spec/preprocessing.md 1.0"},
      {"origin_agent", "focal, else AV, else first agent observed now"},
      {"heading_source", "last distinct displacement, else input heading, else 0"},
      {"map_radius_m", absl::StrCat(m.map_radius)},
      {"class_input", m.class_input ? "true" : "false"}};
  return info;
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
  for (const auto& [key, source] :
       {std::pair{"hd", &hd}, {"osm", osm ? &*osm : nullptr}, {"none", none ? &*none : nullptr}}) {
    if (source == nullptr) continue;
    if (source->stated_card ? source->stated_weights.empty() : source->dir.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("models.", key, ": a model directory is required"));
    }
  }
  if (max_lane_segments_per_scene < 1) {
    return absl::InvalidArgumentError("max_lane_segments_per_scene: must be at least 1");
  }
  return absl::OkStatus();
}

HivtPredictor::HivtPredictor(const HivtPredictorOptions& options, const MapResolver& maps,
                             std::vector<std::shared_ptr<const LoadedModel>> models,
                             std::vector<PredictorInfo> infos)
    : options_(options), maps_(maps), models_(std::move(models)), infos_(std::move(infos)) {}

HivtPredictor::~HivtPredictor() = default;

absl::StatusOr<std::unique_ptr<HivtPredictor>> HivtPredictor::Create(
    const HivtPredictorOptions& options, const MapResolver& maps) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  std::vector<std::shared_ptr<LoadedModel>> loaded;
  // The hd model first: it is the default, and serves the sources that name no model of their own.
  for (const scene::MapSource source : {scene::MapSource::kHd, scene::MapSource::kOsm,
                                        scene::MapSource::kNone, scene::MapSource::kLanelet2}) {
    const std::optional<ModelSource>& own = source == scene::MapSource::kOsm    ? options.osm
                                            : source == scene::MapSource::kNone ? options.none
                                            : source == scene::MapSource::kLanelet2
                                                ? options.lanelet2
                                                : std::nullopt;
    const ModelSource& wanted = source == scene::MapSource::kHd || !own ? options.hd : *own;
    const auto failure = [source](const absl::Status& status) {
      return absl::Status(status.code(),
                          absl::StrCat("models.", SourceKey(source), ": ", status.message()));
    };
    absl::StatusOr<model::ModelDirectory> opened = OpenModelSource(wanted);
    if (!opened.ok()) return failure(opened.status());
    if (absl::Status fits = CheckFitsPreprocessing(opened->card); !fits.ok()) {
      return failure(
          absl::Status(fits.code(), absl::StrCat(opened->weights.string(), ": ", fits.message())));
    }
    // Sources naming the same weights at the same receptive field share one model.
    const auto same = std::find_if(loaded.begin(), loaded.end(), [&](const auto& model) {
      return model->weights_sha256 == opened->weights_sha256 &&
             model->card.model.map_radius == opened->card.model.map_radius &&
             model->card.name == opened->card.name;
    });
    if (same != loaded.end()) {
      (*same)->sources.push_back(source);
      continue;
    }
    model::HivtOptions model_options = opened->card.model;
    model_options.device = options.device;
    absl::StatusOr<std::unique_ptr<model::HivtModel>> model =
        model::HivtModel::Create(model_options, opened->weights);
    if (!model.ok()) return failure(model.status());
    auto entry = std::make_shared<LoadedModel>();
    entry->model = *std::move(model);
    entry->card = std::move(opened->card);
    entry->weights = std::move(opened->weights);
    entry->weights_sha256 = std::move(opened->weights_sha256);
    entry->key = static_cast<int>(loaded.size());
    entry->sources.push_back(source);
    loaded.push_back(std::move(entry));
  }
  std::vector<PredictorInfo> infos;
  std::vector<std::shared_ptr<const LoadedModel>> models;
  for (const std::shared_ptr<LoadedModel>& model : loaded) {
    infos.push_back(DescribeModel(*model, options.device));
    models.push_back(model);
  }
  return std::unique_ptr<HivtPredictor>(
      new HivtPredictor(options, maps, std::move(models), std::move(infos)));
}

std::vector<const PredictorInfo*> HivtPredictor::Models() const {
  std::vector<const PredictorInfo*> models;
  for (const PredictorInfo& info : infos_) models.push_back(&info);
  if (options_.on_model_failure == OnModelFailure::kConstantVelocity) {
    models.push_back(&constant_velocity_.Info());
  }
  return models;
}

const HivtPredictor::LoadedModel& HivtPredictor::ModelFor(scene::MapSource source) const {
  for (const std::shared_ptr<const LoadedModel>& model : models_) {
    if (std::find(model->sources.begin(), model->sources.end(), source) != model->sources.end()) {
      return *model;
    }
  }
  return *models_.front();  // every source has a model (Create); the hd one is the default
}

absl::StatusOr<std::unique_ptr<PreparedScene>> HivtPredictor::Prepare(
    const scene::SceneInput& scene, absl::Time deadline) {
  const absl::Time start = absl::Now();
  HIVT_ASSIGN_OR_RETURN(ResolvedMap resolved, maps_.Resolve(scene, deadline));
  const double map_lookup_s = SecondsSince(start);

  const absl::Time features_start = absl::Now();
  const LoadedModel& model = ModelFor(resolved.source);
  scene::PreprocessOptions preprocess;
  // The lane-actor pairs inside the model are cut at the radius its scenes were selected with.
  preprocess.map_radius_m = model.card.model.map_radius;
  preprocess.max_lane_segments = options_.max_lane_segments_per_scene;
  preprocess.map_field = MapField(scene, resolved.source);
  HIVT_ASSIGN_OR_RETURN(scene::EncodedScene encoded,
                        scene::PreprocessScene(scene, resolved.lanes, preprocess));
  auto prepared = std::make_unique<PreparedHivtScene>();
  prepared->model_key = model.key;
  prepared->encoded = std::move(encoded);
  prepared->map_source_used = resolved.source;
  prepared->map_version = std::move(resolved.version);
  prepared->map_used = std::move(resolved.used);
  prepared->fallback_reason = std::move(resolved.fallback_reason);
  prepared->map_keep_alive = std::move(resolved.keep_alive);
  prepared->fallback_input = WithoutInlineMap(scene);
  prepared->timings.map_lookup_s = map_lookup_s;
  prepared->timings.preprocess_s = SecondsSince(features_start);
  return prepared;
}

absl::StatusOr<std::vector<scene::SceneForecast>> HivtPredictor::RunBatch(
    std::vector<std::unique_ptr<PreparedScene>> scenes) {
  if (scenes.empty()) return std::vector<scene::SceneForecast>{};
  // The batcher cuts batches per model key; a caller that mixes keys gets one forward per key.
  std::vector<absl::StatusOr<scene::SceneForecast>> results(
      scenes.size(), absl::InternalError("scene not forecast"));
  std::vector<bool> done(scenes.size(), false);
  for (size_t first = 0; first < scenes.size(); ++first) {
    if (done[first]) continue;
    const int key = scenes[first]->ModelKey();
    std::vector<size_t> members;
    std::vector<std::unique_ptr<PreparedScene>> group;
    for (size_t i = first; i < scenes.size(); ++i) {
      if (!done[i] && scenes[i]->ModelKey() == key) {
        members.push_back(i);
        group.push_back(std::move(scenes[i]));
        done[i] = true;
      }
    }
    std::vector<absl::StatusOr<scene::SceneForecast>> answered = RunModel(*models_[key], group);
    for (size_t j = 0; j < members.size(); ++j) {
      results[members[j]] = std::move(answered[j]);
      scenes[members[j]] = std::move(group[j]);
    }
  }
  std::vector<size_t> failed;
  for (size_t i = 0; i < results.size(); ++i) {
    if (!results[i].ok()) failed.push_back(i);
  }
  if (!failed.empty()) {
    if (options_.on_model_failure == OnModelFailure::kFail) {
      return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                       absl::StrCat("HiVT could not forecast: ",
                                    StatusDetail(results[failed.front()].status())));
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

// One forward of `model` over its scenes, each scene's output decoded on its own: a forward that
// fails fails them all; a scene whose output is not finite fails alone (scenes share no edge).
std::vector<absl::StatusOr<scene::SceneForecast>> HivtPredictor::RunModel(
    const LoadedModel& model, std::vector<std::unique_ptr<PreparedScene>>& scenes) {
  std::vector<model::HivtInput> inputs;
  inputs.reserve(scenes.size());
  for (const std::unique_ptr<PreparedScene>& prepared : scenes) {
    inputs.push_back(static_cast<const PreparedHivtScene&>(*prepared).encoded.input);
  }
  const absl::Time model_start = absl::Now();
  std::vector<absl::StatusOr<model::HivtOutput>> outputs = model.model->ForwardScenes(inputs);
  const double model_s = SecondsSince(model_start);
  const absl::Time decode_start = absl::Now();
  std::vector<absl::StatusOr<scene::SceneForecast>> forecasts;
  forecasts.reserve(scenes.size());
  for (size_t i = 0; i < scenes.size(); ++i) {
    const auto& prepared = static_cast<const PreparedHivtScene&>(*scenes[i]);
    if (!outputs[i].ok()) {
      forecasts.push_back(outputs[i].status());
      continue;
    }
    absl::StatusOr<scene::SceneForecast> forecast =
        scene::DecodeScene(prepared.encoded.meta, outputs[i]->y_hat, outputs[i]->pi);
    if (forecast.ok()) {
      forecast->map_source_used = prepared.map_source_used;
      forecast->map_version = prepared.map_version;
      forecast->map = prepared.map_used;
      forecast->lane_segments = static_cast<int>(prepared.encoded.lane_segments.size());
      forecast->fallback = !prepared.fallback_reason.empty();
      forecast->fallback_reason = prepared.fallback_reason;
      forecast->model = model.Ref();
      forecast->timings = prepared.timings;
      forecast->timings.model_s = model_s;
    }
    forecasts.push_back(std::move(forecast));
  }
  const double postprocess_s = SecondsSince(decode_start);
  for (absl::StatusOr<scene::SceneForecast>& forecast : forecasts) {
    if (forecast.ok()) forecast->timings.postprocess_s = postprocess_s;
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
    forecast.fallback_reason =
        absl::StrCat("HiVT could not forecast (", StatusDetail(results[i].status()),
                     "); used constant velocity");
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
    for (const std::shared_ptr<const LoadedModel>& model : models_) {
      // A model first used for scenes without a map sees none; the others see a few lanes.
      const bool with_lanes = model->sources.front() != scene::MapSource::kNone;
      const auto failure = [&](const absl::Status& status) {
        return MakeError(
            absl::StatusCode::kInternal, ErrorReason::kInternal,
            absl::StrCat("warm-up forward of model ", model->card.name, " (",
                         SourceKey(model->sources.front()), "): ", StatusDetail(status)));
      };
      scene::PreprocessOptions preprocess;
      preprocess.map_radius_m = model->card.model.map_radius;
      absl::StatusOr<scene::EncodedScene> encoded =
          scene::PreprocessScene(scene, with_lanes ? &lanes : nullptr, preprocess);
      if (!encoded.ok()) return failure(encoded.status());
      std::vector<absl::StatusOr<model::HivtOutput>> output =
          model->model->ForwardScenes(absl::MakeConstSpan(&encoded->input, 1));
      if (!output.front().ok()) return failure(output.front().status());
      absl::StatusOr<scene::SceneForecast> decoded =
          scene::DecodeScene(encoded->meta, output.front()->y_hat, output.front()->pi);
      if (!decoded.ok()) return failure(decoded.status());
    }
    return absl::OkStatus();
  } catch (const std::exception& e) {
    return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                     absl::StrCat("warm-up forward: ", e.what()));
  }
}

}  // namespace hivt::serving
