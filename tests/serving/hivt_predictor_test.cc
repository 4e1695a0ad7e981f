// HivtPredictor end to end on a real scene: map lookup, preprocessing, one forward, decoding. Uses
// the official-format HiVT-128 fixture weights (untrained, so only the output's form is checked).
#include "serving/hivt_predictor.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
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
#include "model/tensor_dict.h"
#include "scene/scenario_csv.h"

namespace hivt::serving {
namespace {

const std::filesystem::path kSceneDir =
    SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151";

class HivtPredictorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::filesystem::path weights =
        SharedPath("fixtures/hivt/c_hivt128_av2_single/weights.pt");
    if (!std::filesystem::exists(weights)) {
      GTEST_SKIP() << "HiVT fixture weights not found at " << weights << " (set HIVT_SHARED_DIR)";
    }
    absl::StatusOr<std::unique_ptr<map::HdMapStore>> store = map::HdMapStore::Create({});
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = *std::move(store);
    ASSERT_TRUE(store_->PreloadDirectory(kSceneDir).ok());
    options_.name = "hivt-128-fixture";
    options_.weights_path = weights.string();
    options_.model.embed_dim = 128;
    options_.model.map_radius = 100.0;
    options_.map_radius_m = 100.0;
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

  std::unique_ptr<HivtPredictor> MakePredictor() {
    absl::StatusOr<std::unique_ptr<HivtPredictor>> predictor =
        HivtPredictor::Create(options_, *store_, nullptr);
    EXPECT_TRUE(predictor.ok()) << predictor.status();
    return predictor.ok() ? *std::move(predictor) : nullptr;
  }

  std::unique_ptr<map::HdMapStore> store_;
  HivtPredictorOptions options_;
  scene::SceneInput scene_;
};

TEST_F(HivtPredictorTest, ForecastsARealSceneWithItsHdMapInTheCityFrame) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  EXPECT_FALSE(predictor->Info().trained);
  EXPECT_EQ(predictor->Info().weights_sha256.size(), 64u);
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_});
  ASSERT_TRUE(result.ok()) << result.status();
  const scene::SceneForecast& forecast = (*result)[0];
  EXPECT_EQ(forecast.map_source_used, scene::MapSource::kHd);
  EXPECT_FALSE(forecast.fallback);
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
    // Untrained weights wander, but the forecast starts at the agent, in the city frame.
    const scene::AgentState& now = inputs.at(agent.track_id)->history.back();
    const auto& first = agent.modes[0].points_m[0];
    EXPECT_LT(std::hypot(first[0] - now.x_m, first[1] - now.y_m), 50.0) << agent.track_id;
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

// Validation bounds coordinates; Predict does not validate, so a scene past float32 reaches the
// model here: two vehicles at x = 1e39 m have float32 positions inf, and inf - inf is NaN in the
// global interactor's relative positions (all pairs of the scene).
TEST_F(HivtPredictorTest, ANonFiniteSceneFallsBackAloneAndTheRestOfItsBatchKeepsHivt) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  scene::SceneInput poisoned;
  poisoned.scene_id = "poisoned";
  poisoned.map_source = scene::MapSource::kNone;
  for (const auto& [id, x, y] : {std::tuple<const char*, double, double>{"ref", 1.0, 0.0},
                                 {"far-1", 1e39, 0.0},
                                 {"far-2", 1e39, 1.0}}) {
    scene::AgentInput agent;
    agent.track_id = id;
    agent.object_type = scene::ObjectType::kVehicle;
    agent.role = std::string(id) == "ref" ? scene::AgentRole::kFocal : scene::AgentRole::kOther;
    for (int t = 0; t < 10; ++t) {
      scene::AgentState state;
      state.valid = true;
      state.x_m = x + t;
      state.y_m = y;
      agent.history.push_back(state);
    }
    poisoned.agents.push_back(std::move(agent));
  }
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor->Predict({scene_, poisoned});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_FALSE((*result)[0].fallback) << (*result)[0].fallback_reason;
  EXPECT_EQ((*result)[0].map_source_used, scene::MapSource::kHd);
  EXPECT_TRUE((*result)[1].fallback);
  EXPECT_NE((*result)[1].fallback_reason.find("non-finite"), std::string::npos)
      << (*result)[1].fallback_reason;
  EXPECT_NE((*result)[1].fallback_reason.find("constant velocity"), std::string::npos);
  EXPECT_EQ((*result)[1].agents.size(), 3u);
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
  options_.on_missing_map = MissingMapPolicy::kFailedPrecondition;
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
  const std::filesystem::path path =
      std::filesystem::path(::testing::TempDir()) /
      (std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + suffix +
       ".pt");
  std::ofstream(path, std::ios::binary)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

// Weights that load but make the forward produce NaN (one poisoned bias), as corrupt weights do.
std::filesystem::path WritePoisonedWeights(const std::filesystem::path& weights) {
  return WriteChangedWeights(
      weights, "decoder.pi.6.bias", [](at::Tensor& bias) { bias.fill_(std::nan("")); }, "");
}

TEST_F(HivtPredictorTest, ANonFiniteForwardFallsBackToConstantVelocityAndSaysWhy) {
  options_.weights_path = WritePoisonedWeights(options_.weights_path).string();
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

TEST_F(HivtPredictorTest, ANonFiniteForwardIsInternalWhenFallbackIsOff) {
  options_.weights_path = WritePoisonedWeights(options_.weights_path).string();
  options_.on_missing_map = MissingMapPolicy::kFailedPrecondition;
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

TEST_F(HivtPredictorTest, EachMapSourceUsedIsAnsweredByItsOwnWeights) {
  const std::string hd_weights = options_.weights_path;
  // Other weights for scenes without a map: the same model with a scaled location head.
  const std::string no_map_weights = WriteChangedWeights(
                                         hd_weights, "decoder.loc.3.weight",
                                         [](at::Tensor& weight) { weight.mul_(3.0); }, "_no_map")
                                         .string();
  scene::SceneInput no_map = scene_;
  no_map.map_source = scene::MapSource::kNone;
  no_map.scene_id = "no-map";

  std::unique_ptr<HivtPredictor> hd_only = MakePredictor();
  options_.weights_path = no_map_weights;
  std::unique_ptr<HivtPredictor> no_map_only = MakePredictor();
  options_.weights_path = hd_weights;
  options_.no_map_weights_path = no_map_weights;
  std::unique_ptr<HivtPredictor> both = MakePredictor();
  ASSERT_TRUE(hd_only && no_map_only && both);

  absl::StatusOr<std::vector<scene::SceneForecast>> mixed = both->Predict({scene_, no_map});
  absl::StatusOr<std::vector<scene::SceneForecast>> by_hd = hd_only->Predict({scene_, no_map});
  absl::StatusOr<std::vector<scene::SceneForecast>> by_no_map = no_map_only->Predict({no_map});
  ASSERT_TRUE(mixed.ok() && by_hd.ok() && by_no_map.ok());
  const auto endpoint = [](const scene::SceneForecast& forecast) {
    return forecast.agents[0].modes[0].points_m[59];
  };
  EXPECT_NEAR(endpoint((*mixed)[0])[0], endpoint((*by_hd)[0])[0], 1e-3);
  EXPECT_NEAR(endpoint((*mixed)[1])[0], endpoint((*by_no_map)[0])[0], 1e-3);
  EXPECT_NEAR(endpoint((*mixed)[1])[1], endpoint((*by_no_map)[0])[1], 1e-3);
  // ... and not what the HD weights say for that scene.
  EXPECT_GT(std::hypot(endpoint((*mixed)[1])[0] - endpoint((*by_hd)[1])[0],
                       endpoint((*mixed)[1])[1] - endpoint((*by_hd)[1])[1]),
            0.1);

  const auto& config = both->Info().config;
  const auto digest = std::find_if(config.begin(), config.end(), [](const auto& entry) {
    return entry.first == "no_map_weights_sha256";
  });
  ASSERT_NE(digest, config.end());
  EXPECT_EQ(digest->second.size(), 64u);
}

TEST_F(HivtPredictorTest, NamesTheMapSourceWeightsThatDoNotLoad) {
  options_.osm_weights_path = "/nonexistent/other.pt";
  const absl::Status status = HivtPredictor::Create(options_, *store_, nullptr).status();
  EXPECT_FALSE(status.ok());
  EXPECT_NE(status.message().find("osm_weights"), std::string::npos) << status;
}

// The Pittsburgh Bloomfield OSM region, as the region cache would hand it out.
OsmRegionLookup PittsburghRegion() {
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create("PIT");
  EXPECT_TRUE(frame.ok()) << frame.status();
  absl::StatusOr<map::OsmLanes> lanes =
      map::LoadOsmLanes(SourceDir() / "data/osm/pit_bloomfield.navmap.osm", **frame);
  EXPECT_TRUE(lanes.ok()) << lanes.status();
  auto region = std::make_shared<map::OsmRegion>();
  region->city_code = "PIT";
  region->version = 1;
  region->source_sha256 = std::string(64, '0');
  region->index = *map::LaneIndex::Build(lanes->polylines);
  return
      [region](scene::City, absl::Time) -> absl::StatusOr<std::shared_ptr<const map::OsmRegion>> {
        return region;
      };
}

TEST_F(HivtPredictorTest, OsmScenesUseTheirOwnReceptiveField) {
  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(
      SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000/scenario.csv");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  scene::SceneInput osm_scene = scenario->scene;
  osm_scene.map_source = scene::MapSource::kOsm;
  osm_scene.agents.resize(8);  // a few agents keep the forward quick
  const auto lane_segments = [&](double osm_radius_m) {
    options_.osm_map_radius_m = osm_radius_m;
    absl::StatusOr<std::unique_ptr<HivtPredictor>> predictor =
        HivtPredictor::Create(options_, *store_, PittsburghRegion());
    EXPECT_TRUE(predictor.ok()) << predictor.status();
    absl::StatusOr<std::vector<scene::SceneForecast>> result = (*predictor)->Predict({osm_scene});
    EXPECT_TRUE(result.ok()) << result.status();
    EXPECT_EQ((*result)[0].map_source_used, scene::MapSource::kOsm);
    return (*result)[0].lane_segments;
  };
  const int at_map_radius = lane_segments(0.0);  // 100 m, as HD scenes
  const int at_125_m = lane_segments(125.0);
  EXPECT_GT(at_map_radius, 100);
  EXPECT_GT(at_125_m, at_map_radius * 5 / 4);
}

TEST_F(HivtPredictorTest, RejectsAMapRadiusThatDiffersFromTheModels) {
  options_.model.map_radius = 50.0;
  EXPECT_EQ(HivtPredictor::Create(options_, *store_, nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(HivtPredictorTest, WarmsUpEveryLoadedModel) {
  std::unique_ptr<HivtPredictor> predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  EXPECT_TRUE(predictor->WarmUp().ok()) << predictor->WarmUp();
  // Poisoned weights for scenes without a map only: the warm-up reaches that second model too.
  options_.no_map_weights_path = WritePoisonedWeights(options_.weights_path).string();
  predictor = MakePredictor();
  ASSERT_NE(predictor, nullptr);
  const absl::Status status = predictor->WarmUp();
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  EXPECT_NE(status.message().find("map source none"), std::string::npos) << status;
  EXPECT_NE(status.message().find("non-finite"), std::string::npos) << status;
}

}  // namespace
}  // namespace hivt::serving
