// preprocess_bench: per real scene of data/av2 and data/av2_sensor, the per-request CPU work of
// the features stage (a parsed, indexed HD map + SceneInput -> EncodedScene), the HiVT-128 forward
// of the same scene (AV2 fixture weights; the HiVT-64 fixtures are AV1-shaped, 20 history steps)
// that the features stage must stay within 10% of, and for scale the parse of an inline map seen
// for the first time and the decoding of one model output.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <benchmark/benchmark.h>

#include "common/paths.h"
#include "map/hd_map_loader.h"
#include "model/hivt_model.h"
#include "model/parity.h"
#include "model/runtime.h"
#include "scene/decode.h"
#include "scene/preprocess.h"
#include "scene/scenario_csv.h"

namespace hivt::scene {
namespace {

namespace fs = std::filesystem;

struct RealScene {
  std::string name;
  std::string map_json;
  std::shared_ptr<const map::HdMap> map;
  ScenarioFile scenario;
};

std::vector<std::unique_ptr<RealScene>> LoadRealScenes() {
  std::vector<std::unique_ptr<RealScene>> scenes;
  for (const char* dataset : {"data/av2", "data/av2_sensor"}) {
    const fs::path root = SharedPath(dataset);
    if (!fs::exists(root)) continue;
    std::vector<fs::path> dirs;
    for (const fs::directory_entry& entry : fs::directory_iterator(root)) {
      if (entry.is_directory()) dirs.push_back(entry.path());
    }
    std::sort(dirs.begin(), dirs.end());
    for (const fs::path& dir : dirs) {
      auto scene = std::make_unique<RealScene>();
      scene->name = dir.filename().string();
      for (const fs::directory_entry& file : fs::directory_iterator(dir)) {
        if (file.path().filename().string().rfind("log_map_archive_", 0) != 0) continue;
        std::ifstream in(file.path(), std::ios::binary);
        scene->map_json.assign(std::istreambuf_iterator<char>(in), {});
      }
      absl::StatusOr<map::HdMap> map = map::ParseHdMapJson(scene->map_json);
      absl::StatusOr<ScenarioFile> scenario = ReadScenarioCsv(dir / "scenario.csv");
      if (!map.ok() || !scenario.ok()) {
        fprintf(stderr, "skipping %s: %s %s\n", scene->name.c_str(),
                map.status().ToString().c_str(), scenario.status().ToString().c_str());
        continue;
      }
      scene->map = std::make_shared<const map::HdMap>(*std::move(map));
      scene->scenario = *std::move(scenario);
      scenes.push_back(std::move(scene));
    }
  }
  return scenes;
}

void BM_Preprocess(benchmark::State& state, const RealScene* scene, double map_radius_m) {
  PreprocessOptions options;
  options.map_radius_m = map_radius_m;
  int64_t nodes = 0, lanes = 0, pairs = 0;
  for (auto _ : state) {
    absl::StatusOr<EncodedScene> encoded =
        PreprocessScene(scene->scenario.scene, &scene->map->index, options);
    if (!encoded.ok()) {
      state.SkipWithError(encoded.status().ToString().c_str());
      return;
    }
    nodes = encoded->num_nodes;
    lanes = encoded->input.lane_vectors.size(0);
    pairs = encoded->input.lane_actor_index.size(1);
    benchmark::DoNotOptimize(encoded);
  }
  state.counters["nodes"] = static_cast<double>(nodes);
  state.counters["lanes"] = static_cast<double>(lanes);
  state.counters["lane_actor_pairs"] = static_cast<double>(pairs);
}

// The fixture model `fixture` (a directory of ../shared/fixtures/hivt), with the serving map
// radius.
std::shared_ptr<const model::HivtModel> LoadFixtureModel(const std::string& fixture) {
  const fs::path dir = SharedPath("fixtures/hivt") / fixture;
  absl::StatusOr<model::HivtOptions> options = model::OptionsFromFixtureConfig(dir / "config.json");
  if (!options.ok()) {
    fprintf(stderr, "skipping forward %s: %s\n", fixture.c_str(),
            options.status().ToString().c_str());
    return nullptr;
  }
  options->map_radius = PreprocessOptions{}.map_radius_m;
  absl::StatusOr<std::unique_ptr<model::HivtModel>> model =
      model::HivtModel::Create(*options, dir / "weights.pt");
  if (!model.ok()) {
    fprintf(stderr, "skipping forward %s: %s\n", fixture.c_str(),
            model.status().ToString().c_str());
    return nullptr;
  }
  return *std::move(model);
}

void BM_Forward(benchmark::State& state, const RealScene* scene,
                std::shared_ptr<const model::HivtModel> model) {
  absl::StatusOr<EncodedScene> encoded =
      PreprocessScene(scene->scenario.scene, &scene->map->index, PreprocessOptions{});
  if (!encoded.ok()) {
    state.SkipWithError(encoded.status().ToString().c_str());
    return;
  }
  for (auto _ : state) {
    absl::StatusOr<model::HivtOutput> output = model->Forward(encoded->input);
    if (!output.ok()) {
      state.SkipWithError(output.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(output);
  }
  state.counters["nodes"] = static_cast<double>(encoded->num_nodes);
}

void BM_ParseHdMap(benchmark::State& state, const RealScene* scene) {
  for (auto _ : state) {
    absl::StatusOr<map::HdMap> map = map::ParseHdMapJson(scene->map_json);
    benchmark::DoNotOptimize(map);
  }
  state.counters["lane_segments"] = static_cast<double>(scene->map->lane_segments.size());
}

void BM_Decode(benchmark::State& state, const RealScene* scene) {
  absl::StatusOr<EncodedScene> encoded =
      PreprocessScene(scene->scenario.scene, &scene->map->index, PreprocessOptions{});
  if (!encoded.ok()) {
    state.SkipWithError(encoded.status().ToString().c_str());
    return;
  }
  const at::Tensor y_hat = at::rand({kMaxModes, encoded->num_nodes, kFutureSteps, 4});
  const at::Tensor pi = at::rand({encoded->num_nodes, kMaxModes});
  for (auto _ : state) {
    absl::StatusOr<SceneForecast> forecast = DecodeScene(encoded->meta, y_hat, pi);
    benchmark::DoNotOptimize(forecast);
  }
}

}  // namespace
}  // namespace hivt::scene

int main(int argc, char** argv) {
  hivt::model::ConfigureRuntime(1);  // the server runs features on a pool, one scene per thread
  benchmark::Initialize(&argc, argv);
  const std::vector<std::unique_ptr<hivt::scene::RealScene>> scenes = hivt::scene::LoadRealScenes();
  if (scenes.empty()) {
    fprintf(stderr, "no scenes under %s\n", hivt::SharedPath("data").c_str());
    return 1;
  }
  for (const auto& scene : scenes) {
    benchmark::RegisterBenchmark(("Preprocess/r100/" + scene->name).c_str(),
                                 hivt::scene::BM_Preprocess, scene.get(), 100.0)
        ->Unit(benchmark::kMicrosecond);
  }
  for (const auto& scene : scenes) {
    benchmark::RegisterBenchmark(("Preprocess/r125/" + scene->name).c_str(),
                                 hivt::scene::BM_Preprocess, scene.get(), 125.0)
        ->Unit(benchmark::kMicrosecond);
  }
  if (const std::shared_ptr<const hivt::model::HivtModel> model =
          hivt::scene::LoadFixtureModel("c_hivt128_av2_single")) {
    for (const auto& scene : scenes) {
      benchmark::RegisterBenchmark(("Forward/HiVT-128/" + scene->name).c_str(),
                                   hivt::scene::BM_Forward, scene.get(), model)
          ->Unit(benchmark::kMicrosecond);
    }
  }
  for (const auto& scene : scenes) {
    benchmark::RegisterBenchmark(("ParseHdMap/" + scene->name).c_str(), hivt::scene::BM_ParseHdMap,
                                 scene.get())
        ->Unit(benchmark::kMicrosecond);
  }
  for (const auto& scene : scenes) {
    benchmark::RegisterBenchmark(("Decode/" + scene->name).c_str(), hivt::scene::BM_Decode,
                                 scene.get())
        ->Unit(benchmark::kMicrosecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
