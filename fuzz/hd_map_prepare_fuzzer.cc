// AV2 log map JSON the way an inline map reaches the model's input in HivtPredictor::Prepare:
// HdMapStore::Insert (digest, parse, the store's budget), then PreprocessScene of a bundled real
// scene on that map's lane index, with the serving lane limit and with a small one (which must
// fail before any lane-actor pair exists). The scene sits where the bundled map's lanes are, so
// mutated lanes land inside its receptive field.
#include <cstdio>
#include <cstdlib>
#include <memory>

#include <absl/strings/string_view.h>

#include "common/paths.h"
#include "fuzz_target.h"
#include "map/hd_map_store.h"
#include "scene/preprocess.h"
#include "scene/scenario_csv.h"

namespace {

constexpr int kServingLaneLimit = 16384;  // HivtPredictorOptions::max_lane_segments_per_scene

const hivt::scene::SceneInput& Scene() {
  static const hivt::scene::SceneInput* const scene = [] {
    const auto path =
        hivt::SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151/scenario.csv";
    absl::StatusOr<hivt::scene::ScenarioFile> file = hivt::scene::ReadScenarioCsv(path);
    if (!file.ok()) {
      std::fprintf(stderr, "hd_map_prepare_fuzzer: %s\n", file.status().ToString().c_str());
      std::abort();
    }
    return new hivt::scene::SceneInput(std::move(file->scene));
  }();
  return *scene;
}

hivt::map::HdMapStore& Store() {
  static hivt::map::HdMapStore* const store = [] {
    absl::StatusOr<std::unique_ptr<hivt::map::HdMapStore>> created =
        hivt::map::HdMapStore::Create(hivt::map::HdMapStoreOptions());
    if (!created.ok()) std::abort();
    return created->release();
  }();
  return *store;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view json(reinterpret_cast<const char*>(data), size);
  // One inline id: each input replaces the last, so the store stays small.
  absl::StatusOr<hivt::map::HdMapStore::Inserted> inserted = Store().Insert(json, "fuzz");
  if (!inserted.ok()) return 0;
  hivt::scene::PreprocessOptions options;
  options.map_field = "hd_map.av2_map_json";
  for (const int limit : {kServingLaneLimit, 8}) {
    options.max_lane_segments = limit;
    (void)hivt::scene::PreprocessScene(Scene(), &inserted->map->index, options);
  }
  return 0;
}
