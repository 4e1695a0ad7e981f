// request_path_bench: where a Predict's CPU goes outside the model, per stage, for every bundled
// scene (data/scenes) sent as the client sends it (all agents forecast): parsing the request
// bytes (heap and arena), converting to the core's types, validating, the constant-velocity
// forecast, and building and serializing the response.
#include <filesystem>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <google/protobuf/arena.h>

#include "common/paths.h"
#include "hivt/v1/prediction_service.pb.h"
#include "scene/scenario_csv.h"
#include "scene/validation.h"
#include "scene_request.h"
#include "service/proto_convert.h"
#include "serving/constant_velocity_predictor.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;

struct BundledScene {
  std::string name;
  std::string request_bytes;  // a serialized PredictRequest with the one scene
};

std::vector<BundledScene> LoadScenes() {
  std::vector<BundledScene> scenes;
  for (const fs::directory_entry& entry : fs::directory_iterator(SourceDir() / "data/scenes")) {
    absl::StatusOr<scene::ScenarioFile> scenario =
        scene::ReadScenarioCsv(entry.path() / "scenario.csv");
    if (!scenario.ok()) continue;
    client::SceneRequestOptions options;
    options.map_source = v1::MAP_SOURCE_NONE;
    absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
    if (!scene.ok()) continue;
    v1::PredictRequest request;
    *request.add_scenes() = *scene;
    scenes.push_back({entry.path().filename().string(), request.SerializeAsString()});
  }
  return scenes;
}

void BM_ParseHeap(benchmark::State& state, const BundledScene* scene) {
  for (auto _ : state) {
    v1::PredictRequest request;
    benchmark::DoNotOptimize(request.ParseFromString(scene->request_bytes));
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(scene->request_bytes.size()));
}

void BM_ParseArena(benchmark::State& state, const BundledScene* scene) {
  for (auto _ : state) {
    google::protobuf::Arena arena;
    auto* request = google::protobuf::Arena::CreateMessage<v1::PredictRequest>(&arena);
    benchmark::DoNotOptimize(request->ParseFromString(scene->request_bytes));
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(scene->request_bytes.size()));
}

void BM_ConvertAndValidate(benchmark::State& state, const BundledScene* scene) {
  v1::PredictRequest request;
  request.ParseFromString(scene->request_bytes);
  for (auto _ : state) {
    absl::StatusOr<std::vector<scene::SceneInput>> inputs = service::FromProto(request, nullptr);
    benchmark::DoNotOptimize(scene::ValidateScenes(*inputs, scene::ValidationLimits()));
  }
}

void BM_ForecastAndRespond(benchmark::State& state, const BundledScene* scene) {
  v1::PredictRequest request;
  request.ParseFromString(scene->request_bytes);
  const std::vector<scene::SceneInput> inputs = *service::FromProto(request, nullptr);
  serving::ConstantVelocityPredictor predictor;
  for (auto _ : state) {
    absl::StatusOr<std::vector<scene::SceneForecast>> forecasts = predictor.Predict(inputs);
    v1::PredictResponse response;
    for (const scene::SceneForecast& forecast : *forecasts) {
      service::ToProto(forecast, response.add_scenes());
    }
    benchmark::DoNotOptimize(response.SerializeAsString());
  }
}

}  // namespace
}  // namespace hivt

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const std::vector<hivt::BundledScene> scenes = hivt::LoadScenes();
  for (const hivt::BundledScene& scene : scenes) {
    benchmark::RegisterBenchmark(("ParseHeap/" + scene.name).c_str(), hivt::BM_ParseHeap, &scene)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("ParseArena/" + scene.name).c_str(), hivt::BM_ParseArena, &scene)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("ConvertAndValidate/" + scene.name).c_str(),
                                 hivt::BM_ConvertAndValidate, &scene)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("ForecastAndRespond/" + scene.name).c_str(),
                                 hivt::BM_ForecastAndRespond, &scene)
        ->Unit(benchmark::kMicrosecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
