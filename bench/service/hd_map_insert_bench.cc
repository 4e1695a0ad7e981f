// hd_map_insert_bench: what a Predict scene that carries an inline AV2 map costs the HD map store
// (HdMapStore::Insert without id) when the store already holds those bytes, against the SHA-256
// every such call paid before the byte comparison, and a first Insert (digest and parse).
// Maps: the bundled AV2 sensor-log map (data/scenes) and the largest shared one, a ~1 MB nuScenes
// scene converted to the AV2 archive form (skipped when $HIVT_SHARED_DIR lacks it).
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "common/paths.h"
#include "common/sha256.h"
#include "map/hd_map_store.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;

struct MapFile {
  std::string name;
  std::string json;
};

std::vector<MapFile> LoadMaps() {
  const std::vector<fs::path> paths = {
      SourceDir() /
          "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000/"
          "log_map_archive_3bffdcff-c3a7-38b6-a0f2-64196d130958____PIT_city_71109.json",
      SharedPath("data/nuscenes/scene-0553_w000/log_map_archive_scene-0553.json")};
  std::vector<MapFile> maps;
  for (const fs::path& path : paths) {
    std::ifstream in(path, std::ios::binary);
    if (!in) continue;
    std::string json((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    maps.push_back({std::to_string(json.size() / 1024) + "KiB", std::move(json)});
  }
  return maps;
}

std::unique_ptr<map::HdMapStore> NewStore() {
  return *map::HdMapStore::Create(map::HdMapStoreOptions{});
}

void BM_InsertHeldBytes(benchmark::State& state, const MapFile* map) {
  std::unique_ptr<map::HdMapStore> store = NewStore();
  if (!store->Insert(map->json).ok()) state.SkipWithError("the map does not parse");
  for (auto _ : state) {
    benchmark::DoNotOptimize(store->Insert(map->json));
  }
  if (store->GetStats().inline_digests != 1) state.SkipWithError("a held map was hashed again");
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(map->json.size()));
}

// The per-call cost of a held map before the byte comparison: its SHA-256 digest.
void BM_Sha256(benchmark::State& state, const MapFile* map) {
  for (auto _ : state) {
    benchmark::DoNotOptimize(Sha256Hex(map->json));
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(map->json.size()));
}

void BM_InsertNewBytes(benchmark::State& state, const MapFile* map) {
  for (auto _ : state) {
    std::unique_ptr<map::HdMapStore> store = NewStore();
    benchmark::DoNotOptimize(store->Insert(map->json));
  }
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(map->json.size()));
}

}  // namespace
}  // namespace hivt

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  const std::vector<hivt::MapFile> maps = hivt::LoadMaps();
  for (const hivt::MapFile& map : maps) {
    benchmark::RegisterBenchmark(("InsertHeldBytes/" + map.name).c_str(), hivt::BM_InsertHeldBytes,
                                 &map)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("Sha256/" + map.name).c_str(), hivt::BM_Sha256, &map)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("InsertNewBytes/" + map.name).c_str(), hivt::BM_InsertNewBytes,
                                 &map)
        ->Unit(benchmark::kMicrosecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
