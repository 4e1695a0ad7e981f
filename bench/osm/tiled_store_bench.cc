// tiled_store_bench: a tiled lane store (map/tiled_lane_store.h) of one extract. Prints, never
// asserts:
//   - build time (`hivt-map build`, as a child process) against `osmium cat FILE -f opl -o
//     /dev/null`, alternating rounds;
//   - a scene's lane lookup (5 agents, the receptive field of preprocessing) in a tile not mapped
//     yet (p50/p99) and in a mapped tile (p50/p99);
//   - resident and mapped bytes per lane vertex (about a kept node) of the mapped tiles;
//   - anonymous and file-backed RSS while scenes all over the region are queried under a budget.
//
//   tiled_store_bench [--osm FILE] [--utm-zone Z --origin-lat D --origin-lon D] [--store DIR]
//                     [--tile-size-m 2000] [--rounds 3] [--budget-mb 64] [--cold 300]
//                     [--sweep 20000] [--compare]
//
// Without --osm it reads Liechtenstein from $HIVT_SHARED_DIR in a UTM 32 frame at Vaduz.
// --compare also loads the whole region into one LaneIndex (small files only) and checks that
// the store gives its segments for every sweep scene.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common/paths.h"
#include "geo/utm_frame.h"
#include "map/osm_lanes.h"
#include "map/region_cache.h"
#include "map/tiled_lane_store.h"

extern char** environ;

namespace hivt::map {
namespace {

using Clock = std::chrono::steady_clock;

constexpr double kSceneRadiusM = 100.0 + 1e-6;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

struct Flags {
  std::filesystem::path osm;
  int utm_zone = 32;
  double origin_lat_deg = 47.14;
  double origin_lon_deg = 9.52;
  std::filesystem::path store;
  double tile_size_m = 2000.0;
  int rounds = 3;
  int64_t budget_mb = 64;
  int sweep = 20000;
  int cold = 300;
  bool compare = false;
};

double RunOsmiumCat(const std::filesystem::path& file) {
  std::vector<std::string> argv = {"osmium", "cat", file.string(), "-f",
                                   "opl",    "-o",  "/dev/null",   "--overwrite"};
  std::vector<char*> args;
  for (std::string& arg : argv) args.push_back(arg.data());
  args.push_back(nullptr);
  const Clock::time_point start = Clock::now();
  pid_t pid = 0;
  if (posix_spawnp(&pid, args[0], nullptr, nullptr, args.data(), environ) != 0) return -1.0;
  int status = 0;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return -1;
  return Seconds(Clock::now() - start);
}

// One `hivt-map build` (the tool next to this binary in the build tree), so that its heap stays
// out of this process's RSS and it runs as operators run it, environment included; wall seconds,
// negative on failure.
double RunHivtMapBuild(const Flags& flags) {
  char self[4096] = {};
  const ssize_t n = readlink("/proc/self/exe", self, sizeof(self) - 1);
  const std::filesystem::path tool =
      std::filesystem::path(std::string(self, n > 0 ? static_cast<size_t>(n) : 0)).parent_path() /
      "../../tools/map/hivt-map";
  char tile[32];
  std::snprintf(tile, sizeof(tile), "%.17g", flags.tile_size_m);
  std::vector<std::string> argv = {tool.string(),   "build",
                                   "--osm",         flags.osm.string(),
                                   "--out",         flags.store.string(),
                                   "--utm-zone",    std::to_string(flags.utm_zone),
                                   "--origin-lat",  std::to_string(flags.origin_lat_deg),
                                   "--origin-lon",  std::to_string(flags.origin_lon_deg),
                                   "--tile-size-m", tile};
  std::vector<char*> args;
  for (std::string& arg : argv) args.push_back(arg.data());
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  const Clock::time_point start = Clock::now();
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return -1.0;
  int status = 0;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return -1;
  const double seconds = Seconds(Clock::now() - start);
  std::printf("    hivt-map build round: %.2f s\n", seconds);
  return seconds;
}

int64_t ProcStatusKb(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key, 0) == 0) return std::atoll(line.c_str() + std::strlen(key));
  }
  return -1;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const size_t index = std::min(values.size() - 1, static_cast<size_t>(p * values.size()));
  return values[index];
}

std::vector<Point2> SceneAround(const Point2& center, std::mt19937& random) {
  std::uniform_real_distribution<double> offset(-40.0, 40.0);
  std::vector<Point2> agents = {center};
  for (int i = 0; i < 4; ++i) {
    agents.push_back(Point2{center.x_m + offset(random), center.y_m + offset(random)});
  }
  return agents;
}

int Run(Flags flags) {
  if (flags.osm.empty()) flags.osm = SharedPath("data/osm/bench/liechtenstein-2024-03-04.osm.pbf");
  if (!std::filesystem::exists(flags.osm)) {
    std::fprintf(stderr, "no %s\n", flags.osm.c_str());
    return 1;
  }
  if (flags.store.empty()) {
    flags.store =
        std::filesystem::temp_directory_path() / ("tiled_store_bench." + std::to_string(getpid()));
  }
  absl::StatusOr<geo::CityFrameParams> frame = geo::UtmFrameAt(
      geo::LonLat{flags.origin_lon_deg, flags.origin_lat_deg}, flags.utm_zone, "bench");
  if (!frame.ok()) {
    std::fprintf(stderr, "%s\n", frame.status().ToString().c_str());
    return 1;
  }
  std::printf("tiled_store_bench: %s (%.1f MB), tiles of %.0f m\n", flags.osm.c_str(),
              std::filesystem::file_size(flags.osm) / 1e6, flags.tile_size_m);

  std::vector<double> osmium_s;
  std::vector<double> build_s;
  for (int round = 0; round < flags.rounds; ++round) {
    osmium_s.push_back(RunOsmiumCat(flags.osm));
    std::printf("    osmium cat round: %.2f s\n", osmium_s.back());
    build_s.push_back(RunHivtMapBuild(flags));
  }
  if (*std::min_element(build_s.begin(), build_s.end()) < 0) return 1;
  const double osmium_median = Percentile(osmium_s, 0.5);
  const double build_median = Percentile(build_s, 0.5);
  std::printf(
      "build          median %.2f s (best %.2f) vs osmium cat median %.2f s (best %.2f): "
      "%.2fx\n",
      build_median, *std::min_element(build_s.begin(), build_s.end()), osmium_median,
      *std::min_element(osmium_s.begin(), osmium_s.end()), build_median / osmium_median);

  const int64_t anon_before_kb = ProcStatusKb("RssAnon:");
  absl::StatusOr<std::unique_ptr<TiledLaneStore>> store =
      TiledLaneStore::Open(flags.store, TiledLaneStoreOptions{int64_t{4} << 30});
  if (!store.ok()) {
    std::fprintf(stderr, "%s\n", store.status().ToString().c_str());
    return 1;
  }
  const TiledLaneStoreInfo info = (*store)->Info();
  std::printf(
      "store          %lld tiles, %.1f MB (%.1f B per kept node), %lld kept nodes, %lld "
      "segments\n",
      static_cast<long long>(info.tiles_total), info.file_bytes / 1e6,
      static_cast<double>(info.file_bytes) / info.num_kept_nodes,
      static_cast<long long>(info.num_kept_nodes), static_cast<long long>(info.num_segments));

  // Scenes at tile centres, in random order: each maps the tile it falls in.
  std::mt19937 random(7);
  std::vector<Point2> centres;
  const CityBox box = info.bbox_city;
  for (double y = std::floor(box.min_y_m / flags.tile_size_m) * flags.tile_size_m; y <= box.max_y_m;
       y += flags.tile_size_m) {
    for (double x = std::floor(box.min_x_m / flags.tile_size_m) * flags.tile_size_m;
         x <= box.max_x_m; x += flags.tile_size_m) {
      centres.push_back(Point2{x + flags.tile_size_m / 2, y + flags.tile_size_m / 2});
    }
  }
  std::shuffle(centres.begin(), centres.end(), random);
  std::vector<double> cold_ms;
  std::vector<std::vector<Point2>> mapped_scenes;
  for (const Point2& centre : centres) {
    if (static_cast<int>(cold_ms.size()) >= flags.cold) break;
    const std::vector<Point2> scene = SceneAround(centre, random);
    const int64_t loaded = (*store)->Usage().tiles_loaded;
    const Clock::time_point start = Clock::now();
    absl::StatusOr<std::vector<LaneSegment>> lanes =
        (*store)->LaneSegmentsNear(scene, kSceneRadiusM);
    const double ms = Seconds(Clock::now() - start) * 1e3;
    if (!lanes.ok()) {
      std::fprintf(stderr, "%s\n", lanes.status().ToString().c_str());
      return 1;
    }
    if ((*store)->Usage().tiles_loaded == loaded) continue;  // no tile there
    cold_ms.push_back(ms);
    mapped_scenes.push_back(scene);
  }
  std::vector<double> warm_ms;
  size_t warm_segments = 0;
  for (int pass = 0; pass < 10; ++pass) {
    for (const std::vector<Point2>& scene : mapped_scenes) {
      const Clock::time_point start = Clock::now();
      absl::StatusOr<std::vector<LaneSegment>> lanes =
          (*store)->LaneSegmentsNear(scene, kSceneRadiusM);
      warm_ms.push_back(Seconds(Clock::now() - start) * 1e3);
      warm_segments += lanes->size();
    }
  }
  const TiledLaneStoreUsage usage = (*store)->Usage();
  std::printf(
      "lookup         not yet mapped: p50 %.2f ms, p99 %.2f ms (%zu scenes, one new tile "
      "each)\n",
      Percentile(cold_ms, 0.5), Percentile(cold_ms, 0.99), cold_ms.size());
  std::printf("lookup         mapped: p50 %.3f ms, p99 %.3f ms (%zu queries, %.0f segments each)\n",
              Percentile(warm_ms, 0.5), Percentile(warm_ms, 0.99), warm_ms.size(),
              warm_ms.empty() ? 0.0 : static_cast<double>(warm_segments) / warm_ms.size());
  std::printf(
      "memory         %lld tiles mapped: %.1f B resident, %.1f B mapped per lane vertex "
      "(%lld vertices)\n",
      static_cast<long long>(usage.tiles_mapped),
      static_cast<double>(usage.resident_bytes) / usage.vertices_mapped,
      static_cast<double>(usage.mapped_bytes) / usage.vertices_mapped,
      static_cast<long long>(usage.vertices_mapped));
  store->reset();

  std::unique_ptr<LaneIndex> whole;
  if (flags.compare) {
    const Clock::time_point start = Clock::now();
    absl::StatusOr<std::unique_ptr<geo::CityFrame>> city = geo::CityFrame::Create(*frame);
    absl::StatusOr<OsmLanes> lanes =
        LoadOsmLanes(flags.osm, **city, RegionCacheOptions().region.lanes);
    absl::StatusOr<LaneIndex> index =
        LaneIndex::Build(lanes->polylines, RegionCacheOptions().region.index);
    whole = std::make_unique<LaneIndex>(*std::move(index));
    std::printf("whole region   loaded in %.2f s, %.1f B per kept node\n",
                Seconds(Clock::now() - start),
                static_cast<double>(whole->ApproximateBytes()) / lanes->report.num_kept_nodes);
  }

  // Scenes all over the region under the budget.
  const int64_t budget = flags.budget_mb << 20;
  absl::StatusOr<std::unique_ptr<TiledLaneStore>> swept =
      TiledLaneStore::Open(flags.store, TiledLaneStoreOptions{budget});
  std::uniform_real_distribution<double> x(box.min_x_m, box.max_x_m);
  std::uniform_real_distribution<double> y(box.min_y_m, box.max_y_m);
  const int64_t anon_open_kb = ProcStatusKb("RssAnon:");
  int64_t max_anon_kb = anon_open_kb;
  int64_t max_file_kb = 0;
  int64_t max_mapped = 0;
  int mismatches = 0;
  const Clock::time_point sweep_start = Clock::now();
  for (int i = 0; i < flags.sweep; ++i) {
    const std::vector<Point2> scene = SceneAround(Point2{x(random), y(random)}, random);
    absl::StatusOr<std::vector<LaneSegment>> lanes =
        (*swept)->LaneSegmentsNear(scene, kSceneRadiusM);
    if (whole != nullptr) {
      const std::vector<LaneSegment> expected =
          whole->Segments(whole->SegmentsNear(scene, kSceneRadiusM));
      mismatches += lanes->size() != expected.size() ||
                    !std::equal(expected.begin(), expected.end(), lanes->begin(),
                                [](const LaneSegment& a, const LaneSegment& b) {
                                  return a.polyline_id == b.polyline_id &&
                                         a.segment_index == b.segment_index &&
                                         a.start_city_m.x_m == b.start_city_m.x_m &&
                                         a.start_city_m.y_m == b.start_city_m.y_m &&
                                         a.end_city_m.x_m == b.end_city_m.x_m &&
                                         a.end_city_m.y_m == b.end_city_m.y_m &&
                                         a.is_intersection == b.is_intersection;
                                });
    }
    if (i % 500 == 0 || i + 1 == flags.sweep) {
      max_anon_kb = std::max(max_anon_kb, ProcStatusKb("RssAnon:"));
      max_file_kb = std::max(max_file_kb, ProcStatusKb("RssFile:"));
      max_mapped = std::max(max_mapped, (*swept)->Usage().mapped_bytes);
    }
  }
  const TiledLaneStoreUsage swept_usage = (*swept)->Usage();
  std::printf(
      "sweep          %d scenes in %.1f s under a %lld MB budget: %lld tiles mapped, %lld "
      "evicted; mapped at most %.1f MB\n",
      flags.sweep, Seconds(Clock::now() - sweep_start), static_cast<long long>(flags.budget_mb),
      static_cast<long long>(swept_usage.tiles_loaded),
      static_cast<long long>(swept_usage.tiles_evicted), max_mapped / 1e6);
  std::printf(
      "rss            RssAnon %.1f MB before open, %.1f MB after, at most %.1f MB while "
      "sweeping (+%.1f MB); RssFile at most %.1f MB\n",
      anon_before_kb / 1e3, anon_open_kb / 1e3, max_anon_kb / 1e3,
      (max_anon_kb - anon_open_kb) / 1e3, max_file_kb / 1e3);
  if (whole != nullptr) {
    std::printf("compare        %d of %d sweep scenes differ from the whole-region index\n",
                mismatches, flags.sweep);
  }
  std::error_code error;
  if (flags.store.filename().string().rfind("tiled_store_bench.", 0) == 0) {
    std::filesystem::remove_all(flags.store, error);
  }
  return 0;
}

}  // namespace
}  // namespace hivt::map

int main(int argc, char** argv) {
  hivt::map::Flags flags;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&] { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
    if (arg == "--osm") {
      flags.osm = value();
    } else if (arg == "--utm-zone") {
      flags.utm_zone = std::atoi(value().c_str());
    } else if (arg == "--origin-lat") {
      flags.origin_lat_deg = std::atof(value().c_str());
    } else if (arg == "--origin-lon") {
      flags.origin_lon_deg = std::atof(value().c_str());
    } else if (arg == "--store") {
      flags.store = value();
    } else if (arg == "--tile-size-m") {
      flags.tile_size_m = std::atof(value().c_str());
    } else if (arg == "--rounds") {
      flags.rounds = std::max(1, std::atoi(value().c_str()));
    } else if (arg == "--budget-mb") {
      flags.budget_mb = std::atoll(value().c_str());
    } else if (arg == "--sweep") {
      flags.sweep = std::atoi(value().c_str());
    } else if (arg == "--cold") {
      flags.cold = std::atoi(value().c_str());
    } else if (arg == "--compare") {
      flags.compare = true;
    } else {
      std::fprintf(stderr, "tiled_store_bench: unknown flag %s (see the file's comment)\n",
                   arg.c_str());
      return 2;
    }
  }
  return hivt::map::Run(flags);
}
