// lanelet2_bench: the Lanelet2 map source against its issue targets (docs/performance.md, "Lanelet2
// maps"). Load: a bundled Lanelet2 map from bytes in memory to indexed lanes in its own frame
// (ParseLanelet2Map), the server's preload of the same file (LoadLanelet2Region: read, digest,
// parse) and, for scale, what finding that frame costs a tool (Lanelet2OwnFrame). Features: per
// bundled scene with an HD map, that map converted to Lanelet2 (hivt-map lanelet2 --from-av2) and
// held by the server as it holds it (preloaded by name, or sent inline again after its first
// parse), what a request pays for its lanes as HivtPredictor::Prepare pays it (MapResolver::Resolve
// then PreprocessScene), next to the same scene's lanes from its HD map (by id, or inline again)
// and the forward of the served HiVT-64 (models/hivt64-hd, ForwardScenes of one scene, as the
// batcher runs it) at one and at the served two intra-op threads. Wall time throughout: libosmium
// parses on threads of its own, the forward on the intra-op threads. Prints, never asserts.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <benchmark/benchmark.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/paths.h"
#include "common/status_macros.h"
#include "geo/city_frame.h"
#include "geo/mgrs.h"
#include "map/hd_map_loader.h"
#include "map/hd_map_store.h"
#include "map/lanelet2_from_av2.h"
#include "map/lanelet2_map.h"
#include "map/osm_region.h"
#include "model/hivt_model.h"
#include "model/model_card.h"
#include "model/runtime.h"
#include "model/threads.h"
#include "scene/preprocess.h"
#include "scene/scene_dir.h"
#include "serving/map_resolver.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;

// The server runs features on its Prepare pool, one scene per thread, and its one worker's
// forwards at two intra-op threads (the embedded defaults).
constexpr int kFeatureThreads = 1;
constexpr int kServedForwardThreads = 2;

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

struct BundledLanelet2Map {
  std::string name;
  fs::path file;
  std::string bytes;
  geo::CityFrameParams frame;
};

// The bundled maps in the frames they declare (Autoware's nodes name their MGRS square).
std::vector<BundledLanelet2Map> LoadBundledLanelet2Maps() {
  std::vector<BundledLanelet2Map> maps;
  for (const char* name : {"karlsruhe_mapping_example", "autoware_test_map"}) {
    BundledLanelet2Map map;
    map.name = name;
    map.file = SourceDir() / "data/lanelet2" / absl::StrCat(name, ".osm");
    map.bytes = ReadBytes(map.file);
    absl::StatusOr<geo::CityFrameParams> frame = map::Lanelet2OwnFrame(map.bytes);
    if (!frame.ok()) {
      fprintf(stderr, "skipping %s: %s\n", name, frame.status().ToString().c_str());
      continue;
    }
    map.frame = *frame;
    maps.push_back(std::move(map));
  }
  return maps;
}

void BM_ParseLanelet2(benchmark::State& state, const BundledLanelet2Map* bundled) {
  int64_t lanes = 0, segments = 0;
  for (auto _ : state) {
    absl::StatusOr<map::Lanelet2Map> map = map::ParseLanelet2Map(bundled->bytes, bundled->frame);
    if (!map.ok()) {
      state.SkipWithError(map.status().ToString().c_str());
      return;
    }
    lanes = static_cast<int64_t>(map->lanes.lane_segments.size());
    segments = map->lanes.index.num_segments();
    benchmark::DoNotOptimize(map);
  }
  state.counters["lanes"] = static_cast<double>(lanes);
  state.counters["lane_segments"] = static_cast<double>(segments);
  state.counters["bytes"] = static_cast<double>(bundled->bytes.size());
}

void BM_PreloadLanelet2(benchmark::State& state, const BundledLanelet2Map* bundled) {
  for (auto _ : state) {
    absl::StatusOr<std::shared_ptr<const map::MapRegion>> region =
        map::LoadLanelet2Region(bundled->file, bundled->name, bundled->frame, {});
    if (!region.ok()) {
      state.SkipWithError(region.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(region);
  }
}

void BM_OwnFrame(benchmark::State& state, const BundledLanelet2Map* bundled) {
  for (auto _ : state) {
    absl::StatusOr<geo::CityFrameParams> frame = map::Lanelet2OwnFrame(bundled->bytes);
    benchmark::DoNotOptimize(frame);
  }
}

// A bundled scene with its HD map, and that map converted to Lanelet2 in the scene's city frame.
struct BundledScene {
  std::string name;
  scene::SceneInput input;  // as the scenario gives it, no map named
  std::string hd_json;
  std::string lanelet2_xml;
  fs::path lanelet2_file;
  std::shared_ptr<const map::MapRegion> lanelet2_region;  // as preloaded
};

std::vector<std::unique_ptr<BundledScene>> LoadBundledScenes(const fs::path& lanelet2_dir) {
  std::vector<std::unique_ptr<BundledScene>> scenes;
  absl::StatusOr<std::vector<fs::path>> dirs = scene::FindSceneDirs(SourceDir() / "data/scenes");
  if (!dirs.ok()) {
    fprintf(stderr, "no bundled scenes: %s\n", dirs.status().ToString().c_str());
    return scenes;
  }
  for (const fs::path& dir : *dirs) {
    const auto skip = [&dir](const absl::Status& status) {
      fprintf(stderr, "skipping %s: %s\n", dir.filename().c_str(), status.ToString().c_str());
    };
    absl::StatusOr<scene::SceneDir> read = scene::ReadSceneDir(dir);
    if (!read.ok()) {
      skip(read.status());
      continue;
    }
    if (!read->hd_map_file.has_value() || !read->scenario.scene.city.has_value()) continue;
    auto scene = std::make_unique<BundledScene>();
    scene->name = dir.filename().string();
    scene->input = std::move(read->scenario.scene);
    scene->hd_json = ReadBytes(*read->hd_map_file);
    absl::StatusOr<map::HdMap> hd = map::ParseHdMapJson(scene->hd_json);
    absl::StatusOr<geo::CityFrameParams> frame =
        geo::FindAv2CityFrame(scene::CityCode(*scene->input.city));
    if (!hd.ok() || !frame.ok()) {
      skip(hd.ok() ? frame.status() : hd.status());
      continue;
    }
    absl::StatusOr<map_tool::Lanelet2Conversion> converted =
        map_tool::ConvertAv2ToLanelet2(*hd, *frame);
    if (!converted.ok()) {
      skip(converted.status());
      continue;
    }
    scene->lanelet2_xml = std::move(converted->osm_xml);
    scene->lanelet2_file = lanelet2_dir / absl::StrCat(scene->name, ".osm");
    if (absl::Status written = WriteFileAtomically(scene->lanelet2_file, scene->lanelet2_xml);
        !written.ok()) {
      skip(written);
      continue;
    }
    absl::StatusOr<std::shared_ptr<const map::MapRegion>> region =
        map::LoadLanelet2Region(scene->lanelet2_file, scene->name, *frame, {});
    if (!region.ok()) {
      skip(region.status());
      continue;
    }
    scene->lanelet2_region = *std::move(region);
    scenes.push_back(std::move(scene));
  }
  return scenes;
}

// How a request brings its scene's map.
enum class MapForm { kHdById, kHdInline, kLanelet2ByName, kLanelet2Inline };

scene::SceneInput RequestFor(const BundledScene& bundled, MapForm form) {
  scene::SceneInput request = bundled.input;
  switch (form) {
    case MapForm::kHdById:
      request.map_source = scene::MapSource::kHd;
      request.hd_map_id = bundled.name;
      break;
    case MapForm::kHdInline:
      request.map_source = scene::MapSource::kHd;
      request.hd_map_json = bundled.hd_json;
      break;
    case MapForm::kLanelet2ByName:
      request.map_source = scene::MapSource::kLanelet2;
      request.lanelet2_name = bundled.name;
      break;
    case MapForm::kLanelet2Inline:
      request.map_source = scene::MapSource::kLanelet2;
      request.lanelet2_xml = bundled.lanelet2_xml;
      break;
  }
  return request;
}

// What the server holds: every scene's HD map under its name, its Lanelet2 map preloaded under the
// same name. Inline maps enter the store on their first request, as they do in the server.
struct HeldMaps {
  std::unique_ptr<map::HdMapStore> store;
  std::unique_ptr<serving::MapResolver> resolver;
};

absl::StatusOr<HeldMaps> HoldMaps(const std::vector<std::unique_ptr<BundledScene>>& scenes) {
  HeldMaps held;
  HIVT_ASSIGN_OR_RETURN(held.store, map::HdMapStore::Create({}));
  for (const auto& scene : scenes) {
    HIVT_RETURN_IF_ERROR(held.store->Insert(scene->hd_json, scene->name).status());
  }
  serving::Lanelet2Maps lanelet2;
  lanelet2.preloaded = [&scenes](
                           const std::string& name,
                           absl::Time) -> absl::StatusOr<std::shared_ptr<const map::MapRegion>> {
    for (const auto& scene : scenes) {
      if (scene->name == name) return scene->lanelet2_region;
    }
    return absl::NotFoundError(name);
  };
  held.resolver = std::make_unique<serving::MapResolver>(
      serving::MapPolicy{}, *held.store, serving::OsmRegionLookup{}, nullptr, std::move(lanelet2));
  return held;
}

// HivtPredictor::Prepare's work for the lanes: the map lookup, then the features in the model's
// receptive field.
absl::StatusOr<scene::EncodedScene> PrepareLanes(const serving::MapResolver& resolver,
                                                 const scene::SceneInput& request,
                                                 const model::HivtModel& model) {
  HIVT_ASSIGN_OR_RETURN(serving::ResolvedMap resolved,
                        resolver.Resolve(request, absl::InfiniteFuture()));
  if (!resolved.fallback_reason.empty()) {
    return absl::FailedPreconditionError(absl::StrCat("fell back: ", resolved.fallback_reason));
  }
  scene::PreprocessOptions preprocess;
  preprocess.map_radius_m = model.Options().map_radius;
  preprocess.map_field = serving::MapField(request, resolved.source);
  return scene::PreprocessScene(request, resolved.lanes, preprocess);
}

void BM_Features(benchmark::State& state, const serving::MapResolver* resolver,
                 const BundledScene* bundled, MapForm form, const model::HivtModel* model) {
  const scene::SceneInput request = RequestFor(*bundled, form);
  // An inline map's first request parses it; the ones timed find it held.
  if (absl::Status first = PrepareLanes(*resolver, request, *model).status(); !first.ok()) {
    state.SkipWithError(first.ToString().c_str());
    return;
  }
  int64_t nodes = 0, lane_vectors = 0, pairs = 0;
  for (auto _ : state) {
    absl::StatusOr<scene::EncodedScene> encoded = PrepareLanes(*resolver, request, *model);
    if (!encoded.ok()) {
      state.SkipWithError(encoded.status().ToString().c_str());
      return;
    }
    nodes = encoded->num_nodes;
    lane_vectors = encoded->input.lane_vectors.size(0);
    pairs = encoded->input.lane_actor_index.size(1);
    benchmark::DoNotOptimize(encoded);
  }
  state.counters["nodes"] = static_cast<double>(nodes);
  state.counters["lanes"] = static_cast<double>(lane_vectors);
  state.counters["lane_actor_pairs"] = static_cast<double>(pairs);
}

void BM_Forward(benchmark::State& state, const serving::MapResolver* resolver,
                const BundledScene* bundled, const model::HivtModel* model, int threads) {
  absl::StatusOr<scene::EncodedScene> encoded =
      PrepareLanes(*resolver, RequestFor(*bundled, MapForm::kLanelet2ByName), *model);
  if (!encoded.ok()) {
    state.SkipWithError(encoded.status().ToString().c_str());
    return;
  }
  model::SetIntraOpThreads(threads);
  benchmark::DoNotOptimize(model->ForwardScenes(absl::MakeConstSpan(&encoded->input, 1)));  // warm
  for (auto _ : state) {
    std::vector<absl::StatusOr<model::HivtOutput>> outputs =
        model->ForwardScenes(absl::MakeConstSpan(&encoded->input, 1));
    if (!outputs.front().ok()) {
      state.SkipWithError(outputs.front().status().ToString().c_str());
      break;
    }
    benchmark::DoNotOptimize(outputs);
  }
  model::SetIntraOpThreads(kFeatureThreads);
  state.counters["nodes"] = static_cast<double>(encoded->num_nodes);
  state.counters["threads"] = threads;
}

// The served HiVT-64 as HivtPredictor::Create loads it.
absl::StatusOr<std::unique_ptr<model::HivtModel>> LoadServedModel() {
  HIVT_ASSIGN_OR_RETURN(model::ModelDirectory opened,
                        model::OpenModelDirectory(AssetsDir() / "models/hivt64-hd"));
  return model::HivtModel::Create(opened.card.model, opened.weights);
}

absl::string_view MapFormName(MapForm form) {
  switch (form) {
    case MapForm::kHdById:
      return "hd_by_id";
    case MapForm::kHdInline:
      return "hd_inline";
    case MapForm::kLanelet2ByName:
      return "lanelet2_preloaded";
    case MapForm::kLanelet2Inline:
      return "lanelet2_inline";
  }
  return "";
}

int RunBenchmarks(int argc, char** argv) {
  model::ConfigureRuntime(kFeatureThreads);
  benchmark::Initialize(&argc, argv);

  const std::vector<BundledLanelet2Map> maps = LoadBundledLanelet2Maps();
  for (const BundledLanelet2Map& map : maps) {
    benchmark::RegisterBenchmark(("Load/parse/" + map.name).c_str(), BM_ParseLanelet2, &map)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
    benchmark::RegisterBenchmark(("Load/preload_file/" + map.name).c_str(), BM_PreloadLanelet2,
                                 &map)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
    benchmark::RegisterBenchmark(("Load/own_frame/" + map.name).c_str(), BM_OwnFrame, &map)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }

  const fs::path lanelet2_dir =
      fs::temp_directory_path() / absl::StrCat("lanelet2_bench_", getpid());
  std::error_code ignored;
  fs::create_directories(lanelet2_dir, ignored);
  const std::vector<std::unique_ptr<BundledScene>> scenes = LoadBundledScenes(lanelet2_dir);
  absl::StatusOr<HeldMaps> held = HoldMaps(scenes);
  absl::StatusOr<std::unique_ptr<model::HivtModel>> model = LoadServedModel();
  if (!held.ok() || !model.ok()) {
    fprintf(stderr, "no features or forwards: %s %s\n", held.status().ToString().c_str(),
            model.status().ToString().c_str());
  } else {
    for (const auto& scene : scenes) {
      for (MapForm form : {MapForm::kLanelet2ByName, MapForm::kHdById, MapForm::kLanelet2Inline,
                           MapForm::kHdInline}) {
        benchmark::RegisterBenchmark(
            absl::StrCat("Features/", MapFormName(form), "/", scene->name).c_str(), BM_Features,
            held->resolver.get(), scene.get(), form, model->get())
            ->Unit(benchmark::kMicrosecond)
            ->UseRealTime();
      }
      for (int threads : {kFeatureThreads, kServedForwardThreads}) {
        benchmark::RegisterBenchmark(
            absl::StrCat("Forward/hivt64-hd/threads:", threads, "/", scene->name).c_str(),
            BM_Forward, held->resolver.get(), scene.get(), model->get(), threads)
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime();
      }
    }
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  fs::remove_all(lanelet2_dir, ignored);
  return 0;
}

}  // namespace
}  // namespace hivt

int main(int argc, char** argv) { return hivt::RunBenchmarks(argc, argv); }
