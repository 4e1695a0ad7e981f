// HivtPredictor end to end on a real scene: map lookup, preprocessing, one forward, decoding. Uses
// the bundled trained HiVT-64 model directories of models/ (card.json + weights.pt).
#include "serving/hivt_predictor.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <tuple>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <torch/serialize.h>

#include "common/paths.h"
#include "geo/city_frame.h"
#include "map/hd_map_store.h"
#include "map/lane_index.h"
#include "map/osm_lanes.h"
#include "map/region_cache.h"
#include "model/model_card.h"
#include "model/tensor_dict.h"
#include "scene/scenario_csv.h"

namespace hivt::serving {
namespace {

const std::filesystem::path kSceneDir =
    SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151";

ModelSource Bundled(const char* name) { return {SourceDir() / "models" / name, {}, {}}; }

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The name of the running test, for files of its own (ctest runs the tests of this binary as
// parallel processes).
std::string TestName() { return ::testing::UnitTest::GetInstance()->current_test_info()->name(); }

// A model directory of this test's own: the bundled HD model's card, changed by `edit`, with
// `weights`; the card records the new weights' digest.
ModelSource MakeModelDir(const std::string& suffix, const std::filesystem::path& weights,
                         const std::function<void(model::ModelCard&)>& edit = {}) {
  const std::filesystem::path bundled = SourceDir() / "models/hivt64-hd/card.json";
  absl::StatusOr<model::ModelCard> card = model::ParseModelCard(ReadText(bundled), "bundled");
  EXPECT_TRUE(card.ok()) << card.status();
  card->weights_sha256.clear();  // the weights may differ: recorded as "not recorded"
  if (edit) edit(*card);
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / absl::StrCat(TestName(), suffix);
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(weights, dir / model::kModelWeightsFile,
                             std::filesystem::copy_options::overwrite_existing);
  absl::StatusOr<std::string> json = model::MergeModelCard(*card, "");
  EXPECT_TRUE(json.ok()) << json.status();
  std::ofstream(dir / model::kModelCardFile) << *json;
  return {dir, {}, {}};
}

class HivtPredictorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<map::HdMapStore>> store = map::HdMapStore::Create({});
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    ASSERT_TRUE(store_->PreloadDirectory(kSceneDir).ok());
    options_.hd = Bundled("hivt64-hd");
    absl::StatusOr<scene::ScenarioFile> scenario =
        scene::ReadScenarioCsv(kSceneDir / "scenario.csv");
    ASSERT_TRUE(scenario.ok()) << scenario.status();
    scene_ = scenario->scene;
    scene_.map_source = scene::MapSource::kHd;
    scene_.hd_map_id = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";
    // Agents without a valid state are not sendable (validation rejects them).
    auto unsendable = [](const scene::AgentInput& agent) {
      return std::none_of(agent.history.begin(), agent.history.end(),
                          [](const scene::AgentState& state) { return state.valid; });
    };
    scene_.agents.erase(std::remove_if(scene_.agents.begin(), scene_.agents.end(), unsendable),
                        scene_.agents.end());
  }

  absl::StatusOr<std::unique_ptr<HivtPredictor>> Create(OsmRegionLookup osm = nullptr) {
    resolvers_.push_back(std::make_unique<MapResolver>(policy_, *store_, std::move(osm)));
    return HivtPredictor::Create(options_, *resolvers_.back());
  }

  std::unique_ptr<HivtPredictor> MakePredictor(OsmRegionLookup osm = nullptr) {
    absl::StatusOr<std::unique_ptr<HivtPredictor>> predictor = Create(std::move(osm));
    EXPECT_TRUE(predictor.ok()) << predictor.status();
    return predictor.ok() ? *std::move(predictor) : nullptr;
  }

  std::unique_ptr<map::HdMapStore> store_;
  MapPolicy policy_;
  std::vector<std::unique_ptr<MapResolver>> resolvers_;  // outlive the predictors made
  HivtPredictorOptions options_;
  scene::SceneInput scene_;
};

TEST_F(HivtPredictorTest, ForecastsARealSceneWithItsHdMapInTheCityFrame) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  EXPECT_TRUE(predictor->Info().trained);
  EXPECT_EQ(predictor->Info().name, "hivt64-hd");
  EXPECT_EQ(predictor->Info().weights_sha256.size(), 64u);
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_});
  ASSERT_TRUE(result.ok()) << result.status();
  const scene::SceneForecast& forecast = (*result)[0];
  EXPECT_EQ(forecast.map_source_used, scene::MapSource::kHd);
  EXPECT_FALSE(forecast.fallback);
  EXPECT_EQ(forecast.model.name, "hivt64-hd");
  EXPECT_TRUE(forecast.model.trained);
  ASSERT_GT(forecast.agents.size(), 10u);
  std::map<std::string, const scene::AgentInput*> inputs;
  for (const scene::AgentInput& agent : scene_.agents) inputs[agent.track_id] = &agent;
  for (const scene::AgentForecast& agent : forecast.agents) {
    ASSERT_EQ(agent.modes.size(), 6u);
    double total = 0.0;
    for (size_t r = 0; r < agent.modes.size(); ++r) {
      total += agent.modes[r].probability;
      if (r > 0) {
        EXPECT_LE(agent.modes[r].probability, agent.modes[r - 1].probability) << agent.track_id;
      }
      ASSERT_EQ(agent.modes[r].points_m.size(), 60u);
      for (const auto& point : agent.modes[r].points_m) {
        ASSERT_TRUE(std::isfinite(point[0]) && std::isfinite(point[1]));
      }
    }
    EXPECT_NEAR(total, 1.0, 1e-6) << agent.track_id;
    // The forecast starts at the agent, in the city frame (0.1 s at most ~5 m away).
    const scene::AgentState& now = inputs.at(agent.track_id)->history.back();
    const auto& first = agent.modes[0].points_m[0];
    EXPECT_LT(std::hypot(first[0] - now.x_m, first[1] - now.y_m), 10.0) << agent.track_id;
  }
  EXPECT_GT(forecast.timings.model_s, 0.0);
  EXPECT_GT(forecast.timings.preprocess_s, 0.0);
}

TEST_F(HivtPredictorTest, RejectsASceneWithMoreLaneSegmentsThanTheLimitNamingIt) {
  options_.max_lane_segments_per_scene = 10;
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  absl::StatusOr<std::unique_ptr<PreparedScene>> prepared =
      predictor->Prepare(scene_, absl::InfiniteFuture());
  ASSERT_EQ(prepared.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(prepared.status().message().find("exceed limits.max_lane_segments_per_scene (10)"),
            std::string::npos)
      << prepared.status();
  // The same scene without its map brings no lanes and passes.
  scene_.map_source = scene::MapSource::kNone;
  EXPECT_TRUE(predictor->Prepare(scene_, absl::InfiniteFuture()).ok());
}

// Peak resident memory of this process so far, in bytes.
int64_t PeakRssBytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<int64_t>(usage.ru_maxrss) * 1024;
}

// An inline map of 20 000 single-point lanes (~2 MB of JSON, 180 000 segments) under 256 agents:
// its lane-actor pairs would take ~1 GB; the limit must stop the scene before they exist.
TEST_F(HivtPredictorTest, RejectsAnInlineMapOverTheLaneLimitBeforeBuildingItsPairs) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  const double x = scene_.agents[0].history.back().x_m;
  const double y = scene_.agents[0].history.back().y_m;
  std::string json = R"({"lane_segments": {)";
  for (int l = 0; l < 20000; ++l) {
    const std::string point = absl::StrCat(R"([{"x": )", x, R"(, "y": )", y, R"(, "z": 0}])");
    absl::StrAppend(&json, l == 0 ? "" : ", ", "\"", l, R"(": {"id": )", l,
                    R"(, "is_intersection": false, "left_lane_boundary": )", point,
                    R"(, "right_lane_boundary": )", point, "}");
  }
  json += "}}";
  scene::SceneInput crowded;
  crowded.scene_id = "crowded";
  crowded.map_source = scene::MapSource::kHd;
  crowded.hd_map_json = json;
  for (int a = 0; a < 256; ++a) {
    scene::AgentInput agent;
    agent.track_id = absl::StrCat("a", a);
    agent.object_type = scene::ObjectType::kVehicle;
    agent.role = a == 0 ? scene::AgentRole::kFocal : scene::AgentRole::kOther;
    for (int t = 0; t < 2; ++t) {
      scene::AgentState state;
      state.valid = true;
      state.x_m = x + 0.01 * a + 0.1 * t;
      state.y_m = y;
      agent.history.push_back(state);
    }
    crowded.agents.push_back(std::move(agent));
  }
  // Parse the map first, so that what follows measures the scene's own tensors.
  ASSERT_TRUE(store_->Insert(json).ok());
  const int64_t rss_before = PeakRssBytes();
  absl::StatusOr<std::unique_ptr<PreparedScene>> prepared =
      predictor->Prepare(crowded, absl::InfiniteFuture());
  const int64_t rss_growth = PeakRssBytes() - rss_before;
  ASSERT_EQ(prepared.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(prepared.status().message(),
                               "invalid_map: hd_map.av2_map_json: lane segments within 100 m of "
                               "the agents exceed limits.max_lane_segments_per_scene (16384)"))
      << prepared.status();
  EXPECT_LT(rss_growth, int64_t{200} << 20) << "the pairs were built before the limit was checked";
}

TEST_F(HivtPredictorTest, NamesTheFieldRelativeToTheSceneWithOneReasonPrefix) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  scene::SceneInput bad_map = scene_;
  bad_map.scene_id = "caller-id";
  bad_map.hd_map_id.clear();
  bad_map.hd_map_json = R"({"lane_segments": {"3": {"is_intersection": false}}})";
  absl::Status status = predictor->Prepare(bad_map, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(),
            "invalid_map: hd_map.av2_map_json: lane_segments[\"3\"].left_lane_boundary: missing");

  scene::SceneInput stale_focal = scene_;
  stale_focal.scene_id = "caller-id";
  size_t focal = 0;
  while (stale_focal.agents[focal].role != scene::AgentRole::kFocal) ++focal;
  stale_focal.agents[focal].history.back().valid = false;
  status = predictor->Prepare(stale_focal, absl::InfiniteFuture()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StartsWith(status.message(),
                               absl::StrCat("invalid_history: agents[", focal, "].states: ")))
      << status;

  options_.max_lane_segments_per_scene = 10;
  predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  status = predictor->Prepare(scene_, absl::InfiniteFuture()).status();
  EXPECT_TRUE(absl::StartsWith(status.message(), "invalid_map: hd_map.log_map_id: lane segments"))
      << status;
}

TEST_F(HivtPredictorTest, AnswersAgentsInRequestOrderWhenTheFocalAgentIsNotFirst) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  // Move the focal agent (node 0 of the model) to the end of the request.
  const auto focal = std::find_if(scene_.agents.begin(), scene_.agents.end(),
                                  [](const auto& a) { return a.role == scene::AgentRole::kFocal; });
  ASSERT_NE(focal, scene_.agents.end());
  std::rotate(focal, focal + 1, scene_.agents.end());
  ASSERT_EQ(scene_.agents.back().role, scene::AgentRole::kFocal);
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_});
  ASSERT_TRUE(result.ok()) << result.status();
  std::vector<std::string> forecast_ids;
  for (const scene::AgentForecast& agent : (*result)[0].agents) {
    forecast_ids.push_back(agent.track_id);
  }
  std::vector<std::string> request_ids;
  for (const scene::AgentInput& agent : scene_.agents) {
    if (std::find(forecast_ids.begin(), forecast_ids.end(), agent.track_id) != forecast_ids.end()) {
      request_ids.push_back(agent.track_id);
    }
  }
  ASSERT_GT(forecast_ids.size(), 10u);
  EXPECT_EQ(forecast_ids, request_ids);
  EXPECT_EQ(forecast_ids.back(), scene_.agents.back().track_id);
}

TEST_F(HivtPredictorTest, FallsBackToNoMapAndSaysWhyWhenTheHdMapIsMissing) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  scene_.hd_map_id = "no-such-map";
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ((*result)[0].map_source_used, scene::MapSource::kNone);
  EXPECT_TRUE((*result)[0].fallback);
  EXPECT_NE((*result)[0].fallback_reason.find("HD map unavailable"), std::string::npos)
      << (*result)[0].fallback_reason;
}

TEST_F(HivtPredictorTest, AnswersFailedPreconditionForAMissingMapWhenConfiguredTo) {
  policy_.on_missing_map = MissingMapPolicy::kFailedPrecondition;
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  scene_.hd_map_id = "no-such-map";
  EXPECT_EQ(predictor->Predict({scene_}).status().code(), absl::StatusCode::kFailedPrecondition);
}

// A copy of `weights` with `change` applied to the named parameter, in a file of this test's own
// (ctest runs the tests of this binary as parallel processes).
std::filesystem::path WriteChangedWeights(const std::filesystem::path& weights,
                                          const std::string& parameter,
                                          const std::function<void(at::Tensor&)>& change,
                                          const std::string& suffix) {
  absl::StatusOr<model::TensorDict> state_dict = model::LoadTensorDict(weights);
  EXPECT_TRUE(state_dict.ok()) << state_dict.status();
  c10::Dict<std::string, at::Tensor> changed;
  for (auto& [name, tensor] : *state_dict) {
    at::Tensor value = tensor.clone();
    if (name == parameter) change(value);
    changed.insert(name, value);
  }
  const std::vector<char> bytes = torch::pickle_save(changed);
  std::filesystem::path path =
      std::filesystem::path(::testing::TempDir()) / (TestName() + suffix + ".pt");
  std::ofstream(path, std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

// Weights that load but make the forward produce NaN (one poisoned bias), as corrupt weights do.
std::filesystem::path WritePoisonedWeights(const std::filesystem::path& weights) {
  return WriteChangedWeights(
      weights, "decoder.pi.6.bias", [](at::Tensor& bias) { bias.fill_(std::nan("")); }, "");
}

const std::filesystem::path kBundledHdWeights = SourceDir() / "models/hivt64-hd/weights.pt";

// Weights whose lane path alone is poisoned: a scene with lanes gets NaN, one without keeps
// finite outputs. Both run in one forward of one model.
TEST_F(HivtPredictorTest, ANonFiniteSceneFallsBackAloneAndTheRestOfItsBatchKeepsHivt) {
  options_.hd =
      MakeModelDir("", WriteChangedWeights(
                           kBundledHdWeights, "local_encoder.al_encoder.is_intersection_embed",
                           [](at::Tensor& embed) { embed.fill_(std::nan("")); }, ""));
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  scene::SceneInput no_map = scene_;
  no_map.scene_id = "no-map";
  no_map.map_source = scene::MapSource::kNone;
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_, no_map});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE((*result)[0].fallback);
  EXPECT_NE((*result)[0].fallback_reason.find("non-finite"), std::string::npos)
      << (*result)[0].fallback_reason;
  EXPECT_NE((*result)[0].fallback_reason.find("constant velocity"), std::string::npos);
  EXPECT_EQ((*result)[0].model.name, kConstantVelocityName);
  EXPECT_FALSE((*result)[1].fallback) << (*result)[1].fallback_reason;
  EXPECT_EQ((*result)[1].model.name, "hivt64-hd");
  EXPECT_EQ((*result)[1].agents.size(), (*result)[0].agents.size());
}

TEST_F(HivtPredictorTest, ANonFiniteForwardFallsBackToConstantVelocityAndSaysWhy) {
  options_.hd = MakeModelDir("", WritePoisonedWeights(kBundledHdWeights));
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_});
  ASSERT_TRUE(result.ok()) << result.status();
  const scene::SceneForecast& forecast = (*result)[0];
  EXPECT_TRUE(forecast.fallback);
  EXPECT_NE(forecast.fallback_reason.find("constant velocity"), std::string::npos)
      << forecast.fallback_reason;
  EXPECT_NE(forecast.fallback_reason.find("non-finite"), std::string::npos);
  EXPECT_EQ(forecast.map_source_used, scene::MapSource::kNone);
  EXPECT_EQ(forecast.model.name, kConstantVelocityName);
  ASSERT_FALSE(forecast.agents.empty());
  for (const scene::AgentForecast& agent : forecast.agents) {
    for (const scene::ForecastMode& mode : agent.modes) {
      EXPECT_TRUE(std::isfinite(mode.probability));
      for (const std::array<double, 2>& point : mode.points_m) {
        ASSERT_TRUE(std::isfinite(point[0]) && std::isfinite(point[1]));
      }
    }
  }
}

TEST_F(HivtPredictorTest, ANonFiniteForwardIsInternalWhenModelFailuresFail) {
  options_.hd = MakeModelDir("", WritePoisonedWeights(kBundledHdWeights));
  options_.on_model_failure = OnModelFailure::kFail;
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  EXPECT_EQ(predictor->Predict({scene_}).status().code(), absl::StatusCode::kInternal);
}

TEST_F(HivtPredictorTest, AutoWithoutAnyMapUsesNoMapWithoutAFallbackFlag) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  scene_.map_source = scene::MapSource::kAuto;
  scene_.hd_map_id.clear();
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ((*result)[0].map_source_used, scene::MapSource::kNone);
  EXPECT_FALSE((*result)[0].fallback);
}

TEST_F(HivtPredictorTest, BatchOfScenesEqualsEachSceneAlone) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  scene::SceneInput no_map = scene_;
  no_map.map_source = scene::MapSource::kNone;
  no_map.scene_id = "no-map";
  absl::StatusOr<std::vector<scene::SceneForecast>> batched = predictor->Predict({scene_, no_map});
  absl::StatusOr<std::vector<scene::SceneForecast>> alone = predictor->Predict({no_map});
  ASSERT_TRUE(batched.ok() && alone.ok());
  const scene::SceneForecast& a = (*batched)[1];
  const scene::SceneForecast& b = (*alone)[0];
  ASSERT_EQ(a.agents.size(), b.agents.size());
  for (size_t i = 0; i < a.agents.size(); ++i) {
    for (size_t r = 0; r < 6; ++r) {
      // float32 model: batching may move results by float summation order only.
      EXPECT_NEAR(a.agents[i].modes[r].probability, b.agents[i].modes[r].probability, 1e-5);
      EXPECT_NEAR(a.agents[i].modes[r].points_m[59][0], b.agents[i].modes[r].points_m[59][0], 1e-3);
    }
  }
}

TEST_F(HivtPredictorTest, EachMapSourceUsedIsAnsweredByItsOwnModel) {
  // Another model for scenes without a map: the same weights with a scaled location head.
  const ModelSource no_map_model =
      MakeModelDir("_no_map",
                   WriteChangedWeights(
                       kBundledHdWeights, "decoder.loc.3.weight",
                       [](at::Tensor& weight) { weight.mul_(3.0); }, "_no_map"),
                   [](model::ModelCard& card) {
                     card.name = "scaled-no-map";
                     card.map_source = "none";
                   });
  scene::SceneInput no_map = scene_;
  no_map.map_source = scene::MapSource::kNone;
  no_map.scene_id = "no-map";

  std::unique_ptr<HivtPredictor> hd_only = MakePredictor();
  options_.hd = no_map_model;
  std::unique_ptr<HivtPredictor> no_map_only = MakePredictor();
  options_.hd = Bundled("hivt64-hd");
  options_.none = no_map_model;
  std::unique_ptr<HivtPredictor> both = MakePredictor();
  ASSERT_TRUE(hd_only && no_map_only && both);

  absl::StatusOr<std::vector<scene::SceneForecast>> mixed = both->Predict({scene_, no_map});
  absl::StatusOr<std::vector<scene::SceneForecast>> by_hd = hd_only->Predict({scene_, no_map});
  absl::StatusOr<std::vector<scene::SceneForecast>> by_no_map = no_map_only->Predict({no_map});
  ASSERT_TRUE(mixed.ok() && by_hd.ok() && by_no_map.ok());
  EXPECT_EQ((*mixed)[0].model.name, "hivt64-hd");
  EXPECT_EQ((*mixed)[1].model.name, "scaled-no-map");
  const auto endpoint = [](const scene::SceneForecast& forecast) {
    return forecast.agents[0].modes[0].points_m[59];
  };
  EXPECT_NEAR(endpoint((*mixed)[0])[0], endpoint((*by_hd)[0])[0], 1e-3);
  EXPECT_NEAR(endpoint((*mixed)[1])[0], endpoint((*by_no_map)[0])[0], 1e-3);
  EXPECT_NEAR(endpoint((*mixed)[1])[1], endpoint((*by_no_map)[0])[1], 1e-3);
  // ... and not what the HD model says for that scene.
  EXPECT_GT(std::hypot(endpoint((*mixed)[1])[0] - endpoint((*by_hd)[1])[0],
                       endpoint((*mixed)[1])[1] - endpoint((*by_hd)[1])[1]),
            0.1);

  const std::vector<const PredictorInfo*> models = both->Models();
  ASSERT_EQ(models.size(), 3u) << "hd, none, then the baseline that answers model failures";
  EXPECT_EQ(models[0]->name, "hivt64-hd");
  EXPECT_EQ(models[0]->map_sources,
            (std::vector<scene::MapSource>{scene::MapSource::kHd, scene::MapSource::kOsm,
                                           scene::MapSource::kLanelet2}));
  EXPECT_EQ(models[1]->name, "scaled-no-map");
  EXPECT_EQ(models[1]->map_sources, std::vector<scene::MapSource>{scene::MapSource::kNone});
  EXPECT_EQ(models[1]->weights_sha256.size(), 64u);
  EXPECT_EQ(models[2]->name, kConstantVelocityName);
}

TEST_F(HivtPredictorTest, NamesTheMapSourceWhoseModelDoesNotLoad) {
  options_.osm = ModelSource{"/nonexistent/model", {}, {}};
  const absl::Status status = Create().status();
  EXPECT_FALSE(status.ok());
  EXPECT_TRUE(absl::StartsWith(status.message(), "models.osm: /nonexistent/model/card.json"))
      << status;
}

TEST_F(HivtPredictorTest, RefusesACardThatDoesNotFitPreprocessingOrItsWeights) {
  options_.hd = MakeModelDir("_steps", kBundledHdWeights,
                             [](model::ModelCard& card) { card.model.historical_steps = 20; });
  absl::Status status = Create().status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(status.message().find("historical_steps is 20, preprocessing gives 50"),
            std::string::npos)
      << status;
  options_.hd = MakeModelDir("_digest", kBundledHdWeights, [](model::ModelCard& card) {
    card.weights_sha256 = std::string(64, 'a');
  });
  status = Create().status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(status.message().find("differs from the card's"), std::string::npos) << status;
}

// The bundled HD model on the bundled Austin scene: the composition (radius, weights, class input,
// decoding) against the values it gave when the model directories were introduced. A change of
// any stage moves them by far more than the float summation order does.
TEST_F(HivtPredictorTest, TheBundledHdModelForecastsTheBundledSceneAsItDid) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_});
  ASSERT_TRUE(result.ok()) << result.status();
  const scene::SceneForecast& forecast = (*result)[0];
  ASSERT_GE(forecast.agents.size(), 3u);
  const struct {
    const char* track_id;
    double x_m, y_m, probability;
  } kGolden[] = {{"138951", -421.6883, 1450.2102, 0.267673},
                 {"139190", -432.5004, 1297.8528, 0.354823},
                 {"139208", -431.6141, 1311.9605, 0.356754}};
  for (size_t i = 0; i < std::size(kGolden); ++i) {
    const scene::AgentForecast& agent = forecast.agents[i];
    EXPECT_EQ(agent.track_id, kGolden[i].track_id);
    EXPECT_NEAR(agent.modes[0].points_m[59][0], kGolden[i].x_m, 5e-3) << agent.track_id;
    EXPECT_NEAR(agent.modes[0].points_m[59][1], kGolden[i].y_m, 5e-3) << agent.track_id;
    EXPECT_NEAR(agent.modes[0].probability, kGolden[i].probability, 1e-4) << agent.track_id;
  }
}

// The Pittsburgh Bloomfield OSM region, as the region cache would hand it out.
OsmRegionLookup PittsburghRegion() {
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create("PIT");
  EXPECT_TRUE(frame.ok()) << frame.status();
  absl::StatusOr<map::OsmLanes> lanes =
      map::LoadOsmLanes(SourceDir() / "data/osm/pit_bloomfield.navmap.osm", **frame);
  EXPECT_TRUE(lanes.ok()) << lanes.status();
  auto region = std::make_shared<map::MapRegion>();
  region->name = "PIT";
  region->version = 1;
  region->source_sha256 = std::string(64, '0');
  region->index = *map::LaneIndex::Build(lanes->polylines);
  return [region](const std::string&,
                  absl::Time) -> absl::StatusOr<std::shared_ptr<const map::MapRegion>> {
    return region;
  };
}

TEST_F(HivtPredictorTest, OsmScenesUseTheReceptiveFieldOfTheirModel) {
  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(
      SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000/scenario.csv");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  scene::SceneInput osm_scene = scenario->scene;
  osm_scene.map_source = scene::MapSource::kOsm;
  osm_scene.agents.resize(8);  // a few agents keep the forward quick
  const auto lane_segments = [&](std::optional<ModelSource> osm_model) {
    options_.osm = std::move(osm_model);
    std::unique_ptr<HivtPredictor> predictor = MakePredictor(PittsburghRegion());
    EXPECT_NE(predictor, nullptr);
    absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({osm_scene});
    EXPECT_TRUE(result.ok()) << result.status();
    EXPECT_EQ((*result)[0].map_source_used, scene::MapSource::kOsm);
    return std::pair((*result)[0].lane_segments, (*result)[0].model.name);
  };
  const auto [by_hd_model, hd_name] = lane_segments(std::nullopt);  // 100 m, as HD scenes
  const auto [by_osm_model, osm_name] = lane_segments(Bundled("hivt64-osm"));  // its card: 125 m
  EXPECT_EQ(hd_name, "hivt64-hd");
  EXPECT_EQ(osm_name, "hivt64-osm");
  EXPECT_GT(by_hd_model, 100);
  EXPECT_GT(by_osm_model, by_hd_model * 5 / 4);
}

TEST_F(HivtPredictorTest, WarmsUpEveryLoadedModel) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  EXPECT_TRUE(predictor->WarmUp().ok()) << predictor->WarmUp();
  // A poisoned model for scenes without a map only: the warm-up reaches that second model too.
  options_.none = MakeModelDir("_poisoned", WritePoisonedWeights(kBundledHdWeights),
                               [](model::ModelCard& card) { card.name = "poisoned"; });
  predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  const absl::Status status = predictor->WarmUp();
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  EXPECT_NE(status.message().find("model poisoned (none)"), std::string::npos) << status;
  EXPECT_NE(status.message().find("non-finite"), std::string::npos) << status;
}

}  // namespace
}  // namespace hivt::serving
