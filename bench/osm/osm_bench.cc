// osm_bench: OSM load + lane features on the largest extract in data/osm/bench, against `osmium
// cat` of the same file in the same run; resident memory per kept node; 100 m radius queries over
// the region's lane index. Prints numbers, never asserts.
//
//   osm_bench [--osm=FILE.osm.pbf] [--no-xml] [benchmark flags]
//
// Without --osm it uses fixtures from $HIVT_SHARED_DIR (data/osm/bench/liechtenstein-...). The XML
// twin (what data/osm/README.md says XML load benchmarks should use) is made with
// `osmium cat -f osm` into a temp dir at start.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <new>
#include <random>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>
#include <malloc.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "common/paths.h"
#include "geo/city_frame.h"
#include "map/lane_index.h"
#include "map/osm_lanes.h"

extern char** environ;

// Heap accounting through the global operator new/delete: live and peak bytes of every C++
// allocation in the process (libosmium's buffers, PROJ; expat and zlib allocate with malloc and are
// not counted). Process-wide by nature, hence globals in this binary
// only. RSS deltas would not do: the allocator keeps freed pages, so a second load shows no growth.
// Off under AddressSanitizer, which owns operator new itself (shared libraries bind to its
// version, so ours would free what it allocated); the debug build only checks that this compiles.
#if defined(__SANITIZE_ADDRESS__)
#define HIVT_OSM_BENCH_COUNTS_HEAP 0
#else
#define HIVT_OSM_BENCH_COUNTS_HEAP 1
#endif

namespace {
std::atomic<int64_t> g_live_heap_bytes{0};
std::atomic<int64_t> g_peak_heap_bytes{0};
}  // namespace

#if HIVT_OSM_BENCH_COUNTS_HEAP
namespace {
void* TrackedAlloc(size_t size, size_t alignment) {
  void* p = alignment <= alignof(std::max_align_t)
                ? std::malloc(size == 0 ? 1 : size)
                : std::aligned_alloc(alignment, (size + alignment - 1) / alignment * alignment);
  if (p == nullptr) throw std::bad_alloc();
  const int64_t live = g_live_heap_bytes.fetch_add(static_cast<int64_t>(malloc_usable_size(p))) +
                       static_cast<int64_t>(malloc_usable_size(p));
  int64_t peak = g_peak_heap_bytes.load(std::memory_order_relaxed);
  while (live > peak && !g_peak_heap_bytes.compare_exchange_weak(peak, live)) {
  }
  return p;
}

void TrackedFree(void* p) {
  if (p == nullptr) return;
  g_live_heap_bytes.fetch_sub(static_cast<int64_t>(malloc_usable_size(p)));
  std::free(p);
}
}  // namespace

void* operator new(size_t size) { return TrackedAlloc(size, 0); }
void* operator new[](size_t size) { return TrackedAlloc(size, 0); }
void* operator new(size_t size, std::align_val_t a) {
  return TrackedAlloc(size, static_cast<size_t>(a));
}
void* operator new[](size_t size, std::align_val_t a) {
  return TrackedAlloc(size, static_cast<size_t>(a));
}
void operator delete(void* p) noexcept { TrackedFree(p); }
void operator delete[](void* p) noexcept { TrackedFree(p); }
void operator delete(void* p, size_t) noexcept { TrackedFree(p); }
void operator delete[](void* p, size_t) noexcept { TrackedFree(p); }
void operator delete(void* p, std::align_val_t) noexcept { TrackedFree(p); }
void operator delete[](void* p, std::align_val_t) noexcept { TrackedFree(p); }
void operator delete(void* p, size_t, std::align_val_t) noexcept { TrackedFree(p); }
void operator delete[](void* p, size_t, std::align_val_t) noexcept { TrackedFree(p); }
#endif  // HIVT_OSM_BENCH_COUNTS_HEAP

namespace hivt::map {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// A UTM-32 frame centred on Vaduz: Liechtenstein is in none of the AV2 cities' zones.
constexpr double kVaduzLat = 47.141;
constexpr double kVaduzLon = 9.521;

absl::StatusOr<std::unique_ptr<geo::CityFrame>> VaduzFrame() {
  geo::CityFrameParams params{"LIE", "vaduz", kVaduzLat, kVaduzLon, 32, 0.0, 0.0};
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> utm = geo::CityFrame::Create(params);
  if (!utm.ok()) return utm.status();
  absl::StatusOr<geo::CityPoint> origin = (*utm)->ToCity(geo::LonLat{kVaduzLon, kVaduzLat});
  if (!origin.ok()) return origin.status();
  params.origin_easting_m = origin->x_m;
  params.origin_northing_m = origin->y_m;
  return geo::CityFrame::Create(params);
}

// Runs a command, waits for it; returns wall seconds, or a negative value if it failed.
double RunCommand(const std::vector<std::string>& argv) {
  std::vector<char*> args;
  for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  const Clock::time_point start = Clock::now();
  pid_t pid = 0;
  if (posix_spawnp(&pid, args[0], nullptr, nullptr, args.data(), environ) != 0) return -1.0;
  int status = 0;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return -1.0;
  }
  return Seconds(Clock::now() - start);
}

struct Summary {
  std::map<std::string, double> osmium_s;  // per format: best osmium cat time
  std::map<std::string, double> load_s;    // per format: best load + features time
};

// The baseline: libosmium's own reader and its cheapest writer, on the same file.
void BM_OsmiumCat(benchmark::State& state, std::string file, std::string format, Summary* summary) {
  double best = 1e30;
  for (auto _ : state) {
    const double seconds =
        RunCommand({"osmium", "cat", file, "-f", "opl", "-o", "/dev/null", "--overwrite"});
    if (seconds < 0) {
      state.SkipWithError("osmium cat failed (is osmium-tool installed?)");
      return;
    }
    state.SetIterationTime(seconds);
    best = std::min(best, seconds);
  }
  summary->osmium_s[format] = best;
}

// A region load as the RegionCache does it: read, build the lane features, index them, drop the
// polylines. Memory is what stays: the index (ApproximateBytes) and, counted on the heap, every
// byte still allocated after the polylines went.
void BM_LoadOsmLanes(benchmark::State& state, std::string file, std::string format,
                     Summary* summary) {
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = VaduzFrame();
  if (!frame.ok()) {
    state.SkipWithError(frame.status().ToString().c_str());
    return;
  }
  OsmLoadReport report;
  double best = 1e30;
  double read_s = 0.0;
  double build_s = 0.0;
  double index_s = 0.0;
  size_t index_bytes = 0;
  int64_t peak_heap_bytes = 0;
  int64_t retained_heap_bytes = 0;
  for (auto _ : state) {
    const int64_t live_before = g_live_heap_bytes.load();
    g_peak_heap_bytes.store(live_before);
    const Clock::time_point start = Clock::now();
    absl::StatusOr<LaneIndex> index = absl::InternalError("not built");
    Clock::time_point read;
    Clock::time_point built;
    {
      absl::StatusOr<OsmRoadNetwork> network = ReadOsmRoadNetwork(file);
      read = Clock::now();
      if (!network.ok()) {
        state.SkipWithError(network.status().ToString().c_str());
        return;
      }
      absl::StatusOr<OsmLanes> lanes = BuildOsmLanes(*network, **frame);
      built = Clock::now();
      if (!lanes.ok()) {
        state.SkipWithError(lanes.status().ToString().c_str());
        return;
      }
      report = lanes->report;
      index = LaneIndex::Build(lanes->polylines);
    }  // the WGS84 network and the polylines go; the index is what a region keeps
    const Clock::time_point indexed = Clock::now();
    if (!index.ok()) {
      state.SkipWithError(index.status().ToString().c_str());
      return;
    }
    state.SetIterationTime(Seconds(indexed - start));
    best = std::min(best, Seconds(indexed - start));
    read_s += Seconds(read - start);
    build_s += Seconds(built - read);
    index_s += Seconds(indexed - built);
    peak_heap_bytes = std::max(peak_heap_bytes, g_peak_heap_bytes.load() - live_before);
    retained_heap_bytes = g_live_heap_bytes.load() - live_before;
    index_bytes = index->ApproximateBytes();
    benchmark::DoNotOptimize(index->num_segments());
  }
  summary->load_s[format] = best;
  const double iterations = static_cast<double>(state.iterations());
  const double kept = static_cast<double>(std::max<int64_t>(1, report.num_kept_nodes));
  state.counters["read_s"] = read_s / iterations;
  state.counters["features_s"] = build_s / iterations;
  state.counters["index_s"] = index_s / iterations;
  state.counters["nodes"] = static_cast<double>(report.num_nodes);
  state.counters["road_ways"] = static_cast<double>(report.num_road_ways);
  state.counters["kept_nodes"] = static_cast<double>(report.num_kept_nodes);
  state.counters["missing_refs"] = static_cast<double>(report.num_missing_node_refs);
  state.counters["markers"] = static_cast<double>(report.num_markers);
  state.counters["polylines"] = static_cast<double>(report.num_polylines);
  state.counters["segments"] = static_cast<double>(report.num_segments);
  state.counters["resident_MB"] = static_cast<double>(index_bytes) / 1e6;
  state.counters["B_per_kept_node"] = static_cast<double>(index_bytes) / kept;
  state.counters["B_per_segment"] =
      static_cast<double>(index_bytes) / static_cast<double>(report.num_segments);
  if (HIVT_OSM_BENCH_COUNTS_HEAP) {
    state.counters["retained_heap_MB"] = static_cast<double>(retained_heap_bytes) / 1e6;
    state.counters["retained_heap_B_per_kept_node"] =
        static_cast<double>(retained_heap_bytes) / kept;
    state.counters["peak_heap_MB"] = static_cast<double>(peak_heap_bytes) / 1e6;
    state.counters["peak_heap_B_per_kept_node"] = static_cast<double>(peak_heap_bytes) / kept;
  }
}

void BM_RadiusQuery100m(benchmark::State& state, std::string file) {
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = VaduzFrame();
  absl::StatusOr<OsmLanes> lanes =
      frame.ok() ? LoadOsmLanes(file, **frame) : absl::StatusOr<OsmLanes>(frame.status());
  if (!lanes.ok()) {
    state.SkipWithError(lanes.status().ToString().c_str());
    return;
  }
  const Clock::time_point build_start = Clock::now();
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(lanes->polylines);
  const double index_build_s = Seconds(Clock::now() - build_start);
  if (!index.ok()) {
    state.SkipWithError(index.status().ToString().c_str());
    return;
  }
  // Queries where agents are: on the roads, a few metres off a random segment start.
  std::mt19937_64 random(4);
  const std::vector<LaneSegment> segments = index->AllSegments();
  std::uniform_int_distribution<size_t> pick(0, segments.size() - 1);
  std::normal_distribution<double> offset_m(0.0, 5.0);
  std::vector<Point2> queries(4096);
  for (Point2& q : queries) {
    const Point2& s = segments[pick(random)].start_city_m;
    q = Point2{s.x_m + offset_m(random), s.y_m + offset_m(random)};
  }
  std::vector<double> latencies_us;
  size_t next = 0;
  size_t found = 0;
  for (auto _ : state) {
    const Point2 agent = queries[next++ % queries.size()];
    const Clock::time_point start = Clock::now();
    // What preprocessing does per scene: find the segments, then read them.
    const std::vector<LaneSegment> near =
        index->Segments(index->SegmentsNear(absl::MakeConstSpan(&agent, 1), 100.0));
    latencies_us.push_back(Seconds(Clock::now() - start) * 1e6);
    found += near.size();
    benchmark::DoNotOptimize(near.data());
  }
  std::sort(latencies_us.begin(), latencies_us.end());
  auto quantile = [&](double q) {
    return latencies_us[std::min(
        latencies_us.size() - 1,
        static_cast<size_t>(q * static_cast<double>(latencies_us.size())))];
  };
  state.counters["p50_us"] = quantile(0.50);
  state.counters["p99_us"] = quantile(0.99);
  state.counters["segments_per_query"] =
      static_cast<double>(found) / static_cast<double>(latencies_us.size());
  state.counters["index_segments"] = static_cast<double>(index->num_segments());
  state.counters["index_MB"] = static_cast<double>(index->ApproximateBytes()) / 1e6;
  state.counters["index_build_s"] = index_build_s;
}

int Main(int argc, char** argv) {
  std::string pbf = SharedPath("data/osm/bench/liechtenstein-2024-03-04.osm.pbf").string();
  bool with_xml = true;
  std::vector<char*> rest = {argv[0]};
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--osm=", 0) == 0) {
      pbf = arg.substr(6);
    } else if (arg == "--no-xml") {
      with_xml = false;
    } else {
      rest.push_back(argv[i]);
    }
  }
  if (!std::filesystem::exists(pbf)) {
    std::fprintf(stderr, "osm_bench: %s does not exist (set HIVT_SHARED_DIR or --osm=)\n",
                 pbf.c_str());
    return 1;
  }
  std::map<std::string, std::string> files = {{"pbf", pbf}};
  const std::filesystem::path xml =
      std::filesystem::temp_directory_path() / ("osm_bench_" + std::to_string(getpid()) + ".osm");
  if (with_xml) {
    if (RunCommand({"osmium", "cat", pbf, "-f", "osm", "-o", xml.string(), "--overwrite"}) < 0) {
      std::fprintf(stderr, "osm_bench: osmium cat -f osm failed; XML benchmarks skipped\n");
    } else {
      files["xml"] = xml.string();
    }
  }

  Summary summary;
  for (const auto& [format, file] : files) {
    benchmark::RegisterBenchmark(("BM_OsmiumCat/" + format).c_str(), BM_OsmiumCat, file, format,
                                 &summary)
        ->UseManualTime()
        ->Unit(benchmark::kMillisecond)
        ->Iterations(5);
    benchmark::RegisterBenchmark(("BM_LoadOsmLanes/" + format).c_str(), BM_LoadOsmLanes, file,
                                 format, &summary)
        ->UseManualTime()
        ->Unit(benchmark::kMillisecond)
        ->Iterations(5);
  }
  benchmark::RegisterBenchmark("BM_RadiusQuery100m", BM_RadiusQuery100m, pbf)
      ->Unit(benchmark::kMicrosecond);

  int bench_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&bench_argc, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();

  std::printf("\nload + features vs osmium cat -f opl -o /dev/null (best of 5, wall):\n");
  for (const auto& [format, load_s] : summary.load_s) {
    auto osmium = summary.osmium_s.find(format);
    if (osmium == summary.osmium_s.end()) continue;
    std::printf("  %-4s ours %.3f s  osmium %.3f s  ratio %.2f (target <= 1.5)\n", format.c_str(),
                load_s, osmium->second, load_s / osmium->second);
  }
  std::filesystem::remove(xml);
  return 0;
}

}  // namespace
}  // namespace hivt::map

int main(int argc, char** argv) { return hivt::map::Main(argc, argv); }
