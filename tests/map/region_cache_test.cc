#include "map/region_cache.h"

#include <cmath>
#include <fstream>
#include <map>
#include <thread>

#include <absl/time/clock.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/mutex.h"
#include "common/paths.h"
#include "common/sha256.h"
#include "geo/mgrs.h"
#include "geo/utm_frame.h"
#include "map/lanelet2_map.h"
#include "map/tiled_lane_store_builder.h"

namespace hivt::map {
namespace {

const std::filesystem::path kPittsburgh = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";
const std::filesystem::path kMiami = SourceDir() / "data/osm/mia_edgewater.navmap.osm";
// Small files: two of Pittsburgh of different sizes, one of Miami and one of Austin.
const std::filesystem::path kPittsburghA =
    SourceDir() / "data/osm/3bffdcff-c3a7-38b6-a0f2-64196d130958.derived.osm";
const std::filesystem::path kPittsburghB =
    SourceDir() / "data/osm/7fab2350-7eaf-3b7e-a39d-6937a4c1bede.derived.osm";
const std::filesystem::path kMiamiSmall =
    SourceDir() / "data/osm/3b3570b4-7b0b-3268-a571-b0889dbf40b6.derived.osm";
const std::filesystem::path kAustinSmall =
    SourceDir() / "data/osm/0a1e6f0a-1817-4a98-b02e-db8c9327d151.derived.osm";
constexpr absl::Duration kSafetyNet = absl::Seconds(60);  // never reached when the code is right

absl::Time Soon() { return absl::Now() + absl::Seconds(60); }  // safety net, never reached

std::filesystem::path TempCopy(const std::filesystem::path& source, const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "hivt_region_cache";
  std::filesystem::create_directories(dir);
  std::filesystem::path copy = dir / name;
  std::filesystem::copy_file(source, copy, std::filesystem::copy_options::overwrite_existing);
  return copy;
}

// Counts what the cache reports.
struct CountingObserver final : RegionCacheObserver {
  void OnLookup(const std::string&, bool hit) override { (hit ? hits : misses)++; }
  void OnLoaded(const std::string&, const absl::Status& status, double) override {
    (status.ok() ? loads : failures)++;
  }
  void OnEvicted(const std::string&) override { evictions++; }
  void OnResidentBytes(int64_t bytes) override { resident = bytes; }
  int hits = 0, misses = 0, loads = 0, failures = 0, evictions = 0;
  int64_t resident = 0;
};

RegionCacheOptions OptionsFor(std::vector<RegionConfig> regions) {
  RegionCacheOptions options;
  options.regions = std::move(regions);
  return options;
}

// Counts finished loads and lets the test wait for the n-th; safe from the loader thread.
class LoadWatcher final : public RegionCacheObserver {
 public:
  void OnLookup(const std::string&, bool) override {
    hivt::MutexLock lock(&mu_);
    ++lookups_;
  }
  void OnLoaded(const std::string&, const absl::Status& status, double) override {
    hivt::MutexLock lock(&mu_);
    if (status.ok()) ++loads_;
  }
  void OnEvicted(const std::string&) override {}
  void OnResidentBytes(int64_t) override {}
  // False when fewer than `n` loads succeeded within the safety net.
  bool AwaitLoads(int n) {
    hivt::MutexLock lock(&mu_);
    return mu_.AwaitWithDeadline([this, n]() ABSL_NO_THREAD_SAFETY_ANALYSIS { return loads_ >= n; },
                                 absl::Now() + kSafetyNet);
  }
  int lookups() {
    hivt::MutexLock lock(&mu_);
    return lookups_;
  }

 private:
  hivt::Mutex mu_;
  int loads_ ABSL_GUARDED_BY(mu_) = 0;
  int lookups_ ABSL_GUARDED_BY(mu_) = 0;
};

// Holds each load of a city after its file was read, until the test lets that load publish
// (RegionCacheTestHooks::before_publish).
class LoadGate {
 public:
  void BeforePublish(const std::string& city) {
    hivt::MutexLock lock(&mu_);
    const int n = ++read_[city];
    mu_.AwaitWithDeadline(
        [this, &city, n]() ABSL_NO_THREAD_SAFETY_ANALYSIS { return open_ || released_[city] >= n; },
        absl::Now() + kSafetyNet);
  }
  // Lets `count` more loads of `city` publish.
  void Release(const std::string& city, int count = 1) {
    hivt::MutexLock lock(&mu_);
    released_[city] += count;
  }
  void OpenForGood() {
    hivt::MutexLock lock(&mu_);
    open_ = true;
  }
  // Until the n-th load of `city` has read its file; false past the safety net.
  bool AwaitRead(const std::string& city, int n) {
    hivt::MutexLock lock(&mu_);
    return mu_.AwaitWithDeadline([this, &city, n]()
                                     ABSL_NO_THREAD_SAFETY_ANALYSIS { return read_[city] >= n; },
                                 absl::Now() + kSafetyNet);
  }

 private:
  hivt::Mutex mu_;
  std::map<std::string, int> read_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, int> released_ ABSL_GUARDED_BY(mu_);
  bool open_ ABSL_GUARDED_BY(mu_) = false;
};

// A cache whose loads wait at a LoadGate, and which calls `on_wait_` when Get or Load starts to
// wait. The gate opens before the cache goes, so that its loader can stop.
class RegionCacheOrderTest : public ::testing::Test {
 protected:
  void Create(RegionCacheOptions options) {
    options.test_hooks.before_publish = [this](const std::string& city) {
      gate_.BeforePublish(city);
    };
    options.test_hooks.on_wait = [this](const std::string& city) {
      if (on_wait_) on_wait_(city);
    };
    absl::StatusOr<std::unique_ptr<RegionCache>> cache = RegionCache::Create(options, nullptr);
    ASSERT_TRUE(cache.ok()) << cache.status();
    cache_ = *std::move(cache);
  }
  void TearDown() override {
    gate_.OpenForGood();
    cache_.reset();
  }
  std::filesystem::path Copy(const std::filesystem::path& source) {
    return TempCopy(
        source,
        std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + ".osm");
  }

  LoadGate gate_;
  std::function<void(const std::string&)> on_wait_;  // set before the call that waits
  std::unique_ptr<RegionCache> cache_;
};

RegionStatus StatusOf(RegionCache& cache, const std::string& city) {
  for (const RegionStatus& status : cache.List()) {
    if (status.name == city) return status;
  }
  return RegionStatus{};
}

TEST(RegionCacheTest, LoadsARegionOnFirstUseAndServesItFromMemoryAfterwards) {
  CountingObserver observer;
  auto cache = RegionCache::Create(OptionsFor({{"PIT", kPittsburgh}}), &observer);
  ASSERT_TRUE(cache.ok()) << cache.status();
  EXPECT_EQ((*cache)->List()[0].state, RegionState::kAbsent);
  absl::StatusOr<std::shared_ptr<const MapRegion>> first = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ((*first)->version, 1);
  EXPECT_GT((*first)->index.num_segments(), 100);
  EXPECT_EQ((*first)->source_sha256, *FileSha256Hex(kPittsburgh));  // the bytes it was built from
  absl::StatusOr<std::shared_ptr<const MapRegion>> second = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(first->get(), second->get())
      << "the second lookup must not load again";  // loads run on the loader thread, reported after
                                                   // Get returns: not counted here
  EXPECT_EQ(observer.misses, 1);
  EXPECT_EQ(observer.hits, 1);
  const RegionStatus status = (*cache)->List()[0];
  EXPECT_EQ(status.state, RegionState::kReady);
  EXPECT_GT(status.resident_bytes, 0);
}

TEST(RegionCacheTest, ACityWithoutARegionIsNotFound) {
  auto cache = RegionCache::Create(OptionsFor({{"PIT", kPittsburgh}}), nullptr);
  ASSERT_TRUE(cache.ok());
  EXPECT_EQ((*cache)->Get("MIA", Soon()).status().code(), absl::StatusCode::kNotFound);
}

TEST(RegionCacheTest, RejectsAnUnknownCityInTheConfig) {
  EXPECT_EQ(RegionCache::Create(OptionsFor({{"XYZ", kPittsburgh}}), nullptr).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// Bloomfield's extract as a region of its own, in a frame pinned near it (not an AV2 frame).
geo::CityFrameParams BloomfieldFrame() {
  absl::StatusOr<geo::CityFrameParams> frame =
      geo::UtmFrameAt(geo::LonLat{-79.952, 40.463}, 0, "bloomfield");
  EXPECT_TRUE(frame.ok()) << frame.status();
  return frame.ok() ? *frame : geo::CityFrameParams{};
}

TEST(RegionCacheTest, ANamedRegionWithAFrameServesAndListsItsNameFrameAndArea) {
  const geo::CityFrameParams frame = BloomfieldFrame();
  auto cache = RegionCache::Create(OptionsFor({{"bloomfield", kPittsburgh, frame}}), nullptr);
  ASSERT_TRUE(cache.ok()) << cache.status();
  const RegionStatus listed = StatusOf(**cache, "bloomfield");
  EXPECT_EQ(listed.name, "bloomfield");
  EXPECT_EQ(listed.frame.utm_zone, 17);
  EXPECT_EQ(listed.frame.origin_easting_m, frame.origin_easting_m);
  EXPECT_EQ(listed.frame.origin_northing_m, frame.origin_northing_m);
  ASSERT_TRUE(listed.area.has_value()) << "known from the file's bounds before any load";
  EXPECT_NEAR(listed.area->box.min_lon_deg, -79.9590815, 1e-7);
  EXPECT_NEAR(listed.area->box.min_lat_deg, 40.4588319, 1e-7);
  EXPECT_NEAR(listed.area->box.max_lon_deg, -79.9452743, 1e-7);
  EXPECT_NEAR(listed.area->box.max_lat_deg, 40.4672439, 1e-7);
  EXPECT_EQ(listed.area->polygon.size(), 4u);
  EXPECT_EQ(listed.state, RegionState::kAbsent) << "bounds alone do not load the file";

  absl::StatusOr<std::shared_ptr<const MapRegion>> region = (*cache)->Get("bloomfield", Soon());
  ASSERT_TRUE(region.ok()) << region.status();
  EXPECT_EQ((*region)->name, "bloomfield");
  EXPECT_EQ((*region)->frame.origin_easting_m, frame.origin_easting_m);
  EXPECT_GT((*region)->index.num_segments(), 100);
  EXPECT_EQ(StatusOf(**cache, "bloomfield").state, RegionState::kReady);
}

// The same file in the AV2 PIT frame and in Bloomfield's own frame: its lanes move by the
// difference of the origins (one zone, so a translation).
TEST(RegionCacheTest, ANamedRegionsLanesAreInItsOwnFrame) {
  const geo::CityFrameParams frame = BloomfieldFrame();
  auto cache = RegionCache::Create(
      OptionsFor({{"PIT", kPittsburgh}, {"bloomfield", kPittsburgh, frame}}), nullptr);
  ASSERT_TRUE(cache.ok()) << cache.status();
  absl::StatusOr<std::shared_ptr<const MapRegion>> pit = (*cache)->Get("PIT", Soon());
  absl::StatusOr<std::shared_ptr<const MapRegion>> own = (*cache)->Get("bloomfield", Soon());
  ASSERT_TRUE(pit.ok() && own.ok());
  const geo::CityFrameParams av2 = *geo::FindAv2CityFrame("PIT");
  EXPECT_EQ((*pit)->frame.origin_easting_m, av2.origin_easting_m);
  const std::vector<LaneSegment> in_pit = (*pit)->index.AllSegments();
  const std::vector<LaneSegment> in_own = (*own)->index.AllSegments();
  ASSERT_EQ(in_pit.size(), in_own.size());
  ASSERT_GT(in_pit.size(), 100u);
  const double dx = av2.origin_easting_m - frame.origin_easting_m;
  const double dy = av2.origin_northing_m - frame.origin_northing_m;
  for (size_t i = 0; i < in_pit.size(); ++i) {
    ASSERT_EQ(in_pit[i].polyline_id, in_own[i].polyline_id);
    ASSERT_NEAR(in_own[i].start_city_m.x_m, in_pit[i].start_city_m.x_m + dx, 1e-6) << i;
    ASSERT_NEAR(in_own[i].start_city_m.y_m, in_pit[i].start_city_m.y_m + dy, 1e-6) << i;
  }
  EXPECT_LT(std::hypot(in_own[0].start_city_m.x_m, in_own[0].start_city_m.y_m), 1500.0)
      << "near Bloomfield's own origin";
}

TEST(RegionCacheTest, ANamedRegionWithoutAFrameIsRefusedNamingTheFrameField) {
  const absl::StatusOr<std::unique_ptr<RegionCache>> cache =
      RegionCache::Create(OptionsFor({{"PIT", kPittsburgh}, {"bloomfield", kPittsburgh}}), nullptr);
  EXPECT_EQ(cache.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(cache.status().message()), ::testing::HasSubstr("regions[1].frame"));
}

TEST(RegionCacheTest, AnAv2CodeWithAnotherFrameIsRefused) {
  const absl::StatusOr<std::unique_ptr<RegionCache>> cache =
      RegionCache::Create(OptionsFor({{"PIT", kPittsburgh, BloomfieldFrame()}}), nullptr);
  EXPECT_EQ(cache.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(cache.status().message()), ::testing::HasSubstr("regions[0].frame"));
  // Its own AV2 frame, given, is accepted.
  EXPECT_TRUE(RegionCache::Create(OptionsFor({{"PIT", kPittsburgh, *geo::FindAv2CityFrame("PIT")}}),
                                  nullptr)
                  .ok());
}

TEST(RegionCacheTest, ARepeatedNameIsRefused) {
  const absl::StatusOr<std::unique_ptr<RegionCache>> cache =
      RegionCache::Create(OptionsFor({{"bloomfield", kPittsburgh, BloomfieldFrame()},
                                      {"bloomfield", kPittsburghA, BloomfieldFrame()}}),
                          nullptr);
  EXPECT_EQ(cache.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(cache.status().message()), ::testing::HasSubstr("regions[1].name"));
}

TEST(RegionCacheTest, ANameSpellingAnAv2CityIsRefusedNamingTheNameField) {
  const absl::StatusOr<std::unique_ptr<RegionCache>> cache =
      RegionCache::Create(OptionsFor({{"pittsburgh", kPittsburgh, BloomfieldFrame()}}), nullptr);
  EXPECT_EQ(cache.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(cache.status().message()), ::testing::HasSubstr("regions[0].name"));
  EXPECT_THAT(std::string(cache.status().message()), ::testing::HasSubstr("\"PIT\""));
}

TEST(RegionCacheTest, FindGivesTheRegionWhoseBoxHoldsAPointAndNothingOutside) {
  auto cache = RegionCache::Create(
      OptionsFor({{"bloomfield", kPittsburgh, BloomfieldFrame()}, {"MIA", kMiami}}), nullptr);
  ASSERT_TRUE(cache.ok()) << cache.status();
  EXPECT_EQ((*cache)->Find(geo::LonLat{-79.952, 40.463}), "bloomfield");
  EXPECT_EQ((*cache)->Find(geo::LonLat{-79.940, 40.463}), std::nullopt) << "1 km east of its box";
  EXPECT_EQ((*cache)->Find(geo::LonLat{-80.0129, 40.4418}), std::nullopt) << "downtown Pittsburgh";
  EXPECT_EQ((*cache)->Find(geo::LonLat{9.52, 47.14}), std::nullopt) << "Vaduz";
  ASSERT_TRUE((*cache)->Area("bloomfield").has_value());
  EXPECT_EQ((*cache)->Area("nowhere"), std::nullopt);
}

TEST(RegionCacheTest, ARegionsFrameIsTheConfiguredOneNotDerivedFromItsFile) {
  // An origin 30 km from the extract, in the neighbouring zone: nothing in the file suggests it.
  absl::StatusOr<geo::CityFrameParams> pinned =
      geo::UtmFrameAt(geo::LonLat{-79.6, 40.2}, 18, "whatever");
  ASSERT_TRUE(pinned.ok()) << pinned.status();
  auto cache = RegionCache::Create(OptionsFor({{"bloomfield", kPittsburgh, *pinned}}), nullptr);
  ASSERT_TRUE(cache.ok()) << cache.status();
  const std::optional<geo::CityFrameParams> frame = (*cache)->Frame("bloomfield");
  ASSERT_TRUE(frame.has_value());
  EXPECT_EQ(frame->code, "bloomfield") << "the frame takes its region's name";
  EXPECT_EQ(frame->utm_zone, 18);
  EXPECT_EQ(frame->origin_easting_m, pinned->origin_easting_m);
  EXPECT_EQ(frame->origin_northing_m, pinned->origin_northing_m);
  EXPECT_EQ(frame->origin_lon_deg, pinned->origin_lon_deg);
  EXPECT_EQ(frame->origin_lat_deg, pinned->origin_lat_deg);
  EXPECT_EQ((*cache)->Frame("nowhere"), std::nullopt);
  EXPECT_EQ((*cache)->Frame("PIT"), std::nullopt) << "not configured";
}

TEST(RegionCacheTest, AnAv2RegionsFrameIsItsAv2Frame) {
  auto cache = RegionCache::Create(OptionsFor({{"PIT", kPittsburgh}}), nullptr);
  ASSERT_TRUE(cache.ok()) << cache.status();
  const std::optional<geo::CityFrameParams> frame = (*cache)->Frame("PIT");
  ASSERT_TRUE(frame.has_value());
  const geo::CityFrameParams av2 = *geo::FindAv2CityFrame("PIT");
  EXPECT_EQ(frame->utm_zone, av2.utm_zone);
  EXPECT_EQ(frame->origin_easting_m, av2.origin_easting_m);
  EXPECT_EQ(frame->origin_northing_m, av2.origin_northing_m);
  EXPECT_EQ(frame->city_name, "pittsburgh");
}

TEST(RegionCacheTest, ABrokenFileFailsThatRegionWithTheReasonAndLeavesOthersServing) {
  const std::filesystem::path broken =
      std::filesystem::temp_directory_path() / "hivt_region_cache_broken.osm";
  std::ofstream(broken) << "<osm version=\"0.6\"><node id=\"1\" lat=";  // truncated XML
  auto cache = RegionCache::Create(OptionsFor({{"MIA", broken}, {"PIT", kPittsburgh}}), nullptr);
  ASSERT_TRUE(cache.ok());
  absl::StatusOr<std::shared_ptr<const MapRegion>> miami = (*cache)->Get("MIA", Soon());
  EXPECT_EQ(miami.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(miami.status().message().find("hivt_region_cache_broken.osm"), std::string::npos)
      << miami.status();
  EXPECT_TRUE((*cache)->Get("PIT", Soon()).ok());
  for (const RegionStatus& status : (*cache)->List()) {
    if (status.name == "MIA") {
      EXPECT_EQ(status.state, RegionState::kFailed);
      EXPECT_FALSE(status.reason.empty());
    }
  }
}

TEST(RegionCacheTest, AMissingFileFailsTheRegion) {
  auto cache = RegionCache::Create(OptionsFor({{"PIT", "/nonexistent/pit.osm.pbf"}}), nullptr);
  ASSERT_TRUE(cache.ok());
  EXPECT_EQ((*cache)->Get("PIT", Soon()).status().code(), absl::StatusCode::kFailedPrecondition);
}

// Get notices the change by itself (no Load): it keeps answering the loaded version while the
// reload runs in the background, then the new one.
TEST(RegionCacheTest, GetReloadsAChangedFileWhileEarlierRequestsKeepTheirVersion) {
  const std::filesystem::path file = TempCopy(kPittsburghA, "get_reloads_pit.osm");
  LoadWatcher watcher;
  auto cache = RegionCache::Create(OptionsFor({{"PIT", file}}), &watcher);
  ASSERT_TRUE(cache.ok());
  absl::StatusOr<std::shared_ptr<const MapRegion>> old_version = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(old_version.ok());
  ASSERT_TRUE(watcher.AwaitLoads(1));
  std::filesystem::copy_file(kPittsburghB, file, std::filesystem::copy_options::overwrite_existing);
  absl::StatusOr<std::shared_ptr<const MapRegion>> during = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(during.ok()) << during.status();
  EXPECT_EQ((*during)->version, 1) << "the reload runs in the background";
  ASSERT_TRUE(watcher.AwaitLoads(2)) << "the changed file was not reloaded";
  absl::StatusOr<std::shared_ptr<const MapRegion>> new_version = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(new_version.ok());
  EXPECT_EQ((*new_version)->version, 2);
  EXPECT_EQ((*new_version)->source_sha256, *FileSha256Hex(kPittsburghB));
  EXPECT_EQ((*old_version)->version, 1) << "a request's region never changes under it";
  EXPECT_EQ((*old_version)->source_sha256, *FileSha256Hex(kPittsburghA));
  EXPECT_GT((*old_version)->index.num_segments(), 0);
}

// The preloaded Lanelet2 maps' cache: its loader builds each map in its region's frame at start,
// and a changed file is reloaded as an OSM region's is.
TEST(RegionCacheTest, ACacheWithItsOwnLoaderPreloadsLanelet2MapsAndReloadsAChangedOne) {
  const std::filesystem::path file =
      TempCopy(SourceDir() / "data/lanelet2/autoware_test_map.osm", "reloads_kashiwa.osm");
  const geo::CityFrameParams grid = *geo::MgrsFrame("54SVE");
  RegionCacheOptions options;
  options.regions = {{"kashiwa", file, grid}};
  options.preload = true;
  options.load = [](const RegionConfig& config, int64_t version) {
    return LoadLanelet2Region(config.osm_path, config.name, *config.frame, Lanelet2Options(),
                              version);
  };
  LoadWatcher watcher;
  auto cache = RegionCache::Create(options, &watcher);
  ASSERT_TRUE(cache.ok()) << cache.status();
  ASSERT_TRUE(watcher.AwaitLoads(1)) << "loaded at start";
  absl::StatusOr<std::shared_ptr<const MapRegion>> first = (*cache)->Get("kashiwa", Soon());
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ((*first)->version, 1);
  EXPECT_GT((*first)->num_segments(), 100);
  EXPECT_EQ((*first)->frame.origin_easting_m, grid.origin_easting_m);
  EXPECT_EQ((*first)->source_sha256, *FileSha256Hex(file));
  ASSERT_TRUE((*cache)->Area("kashiwa").has_value()) << "the hull of its lanes' nodes";
  EXPECT_NEAR((*cache)->Area("kashiwa")->box.min_lat_deg, 35.9, 0.1);

  std::ofstream(file, std::ios::app) << "<!-- edited -->\n";
  ASSERT_TRUE((*cache)->Get("kashiwa", Soon()).ok());  // notices the change
  ASSERT_TRUE(watcher.AwaitLoads(2)) << "the changed file was not reloaded";
  absl::StatusOr<std::shared_ptr<const MapRegion>> second = (*cache)->Get("kashiwa", Soon());
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ((*second)->version, 2);
  EXPECT_NE((*second)->source_sha256, (*first)->source_sha256);
  EXPECT_EQ((*second)->num_segments(), (*first)->num_segments());
}

// Three regions, a budget for two: the one used least recently goes, which is neither the first
// loaded nor the first by city code.
TEST(RegionCacheTest, EvictsTheLeastRecentlyUsedRegionOverBudget) {
  const std::vector<RegionConfig> regions = {
      {"ATX", kAustinSmall}, {"MIA", kMiamiSmall}, {"PIT", kPittsburghA}};
  int64_t total_bytes = 0;
  {
    auto measure = RegionCache::Create(OptionsFor(regions), nullptr);
    ASSERT_TRUE(measure.ok());
    for (const RegionConfig& region : regions) {
      ASSERT_TRUE((*measure)->Get(region.name, Soon()).ok()) << region.name;
    }
    for (const RegionStatus& status : (*measure)->List()) {
      ASSERT_GT(status.resident_bytes, 1) << status.name;
      total_bytes += status.resident_bytes;
    }
  }
  RegionCacheOptions options = OptionsFor(regions);
  options.memory_budget_bytes = total_bytes - 1;  // any two fit, all three do not
  auto cache = RegionCache::Create(options, nullptr);
  ASSERT_TRUE(cache.ok());
  ASSERT_TRUE((*cache)->Get("MIA", Soon()).ok());
  ASSERT_TRUE((*cache)->Get("PIT", Soon()).ok());
  ASSERT_TRUE((*cache)->Get("MIA", Soon()).ok());  // MIA is now used more recently than PIT
  ASSERT_TRUE((*cache)->Get("ATX", Soon()).ok());
  EXPECT_EQ(StatusOf(**cache, "ATX").state, RegionState::kReady);
  EXPECT_EQ(StatusOf(**cache, "MIA").state, RegionState::kReady) << "used after PIT: kept";
  EXPECT_EQ(StatusOf(**cache, "PIT").state, RegionState::kAbsent) << "least recently used";
  EXPECT_TRUE((*cache)->Get("PIT", Soon()).ok()) << "an evicted region loads again on use";
}

// Every region loads without a single Get or Load.
TEST(RegionCacheTest, PreloadLoadsEveryRegionAtStart) {
  RegionCacheOptions options = OptionsFor({{"MIA", kMiamiSmall}, {"PIT", kPittsburghA}});
  options.preload = true;
  LoadWatcher watcher;
  auto cache = RegionCache::Create(options, &watcher);
  ASSERT_TRUE(cache.ok());
  for (const RegionStatus& status : (*cache)->List()) {
    EXPECT_NE(status.state, RegionState::kAbsent) << status.name << ": queued at start";
  }
  ASSERT_TRUE(watcher.AwaitLoads(2)) << "preload did not load every region";
  for (const RegionStatus& status : (*cache)->List()) {
    EXPECT_EQ(status.state, RegionState::kReady) << status.name;
    EXPECT_EQ(status.version, 1) << status.name;
  }
  EXPECT_EQ(watcher.lookups(), 0);
}

TEST(RegionCacheTest, WithoutPreloadNothingLoadsBeforeUse) {
  auto cache = RegionCache::Create(OptionsFor({{"PIT", kPittsburghA}}), nullptr);
  ASSERT_TRUE(cache.ok());
  EXPECT_EQ((*cache)->List()[0].state, RegionState::kAbsent);
}

TEST(RegionCacheTest, RejectsANegativeWaiterLimit) {
  RegionCacheOptions options = OptionsFor({{"PIT", kPittsburghA}});
  options.max_waiters = -1;
  EXPECT_THAT(RegionCache::Create(options, nullptr).status().message(),
              ::testing::HasSubstr("regions.max_waiters"));
}

TEST(RegionCacheTest, AnswersUnavailableWhenTheDeadlinePassesDuringTheLoad) {
  auto cache = RegionCache::Create(OptionsFor({{"PIT", kPittsburgh}}), nullptr);
  ASSERT_TRUE(cache.ok());
  // A deadline already past: the load is queued, the caller is not held. Get holds the cache's
  // lock from queueing to answering, so the loader cannot have finished in between.
  EXPECT_EQ((*cache)->Get("PIT", absl::InfinitePast()).status().code(),
            absl::StatusCode::kUnavailable);
  EXPECT_TRUE((*cache)->Get("PIT", Soon()).ok());
}

// A region evicted while its reload is queued (the file changed, then another city's load
// pushed it out) reads as loading, and the next Get waits for that reload instead of answering
// UNAVAILABLE at once.
TEST_F(RegionCacheOrderTest, AnEvictedRegionWhoseReloadIsQueuedIsWaitedFor) {
  const std::filesystem::path pit = Copy(kPittsburghA);
  RegionCacheOptions options = OptionsFor({{"PIT", pit}, {"MIA", kMiamiSmall}});
  options.memory_budget_bytes = 1;  // room for the newest region only
  Create(options);
  gate_.Release("PIT");
  absl::StatusOr<std::shared_ptr<const MapRegion>> first = cache_->Get("PIT", Soon());
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ(cache_->Get("MIA", absl::InfinitePast()).status().code(),
            absl::StatusCode::kUnavailable);  // queued, not waited for
  ASSERT_TRUE(gate_.AwaitRead("MIA", 1));
  std::filesystem::copy_file(kPittsburghB, pit, std::filesystem::copy_options::overwrite_existing);
  absl::StatusOr<std::shared_ptr<const MapRegion>> during = cache_->Get("PIT", Soon());
  ASSERT_TRUE(during.ok()) << during.status();  // the reload is queued behind MIA
  EXPECT_EQ((*during)->version, 1);
  gate_.Release("MIA");
  ASSERT_TRUE(gate_.AwaitRead("PIT", 2));  // MIA is in and PIT out; PIT's reload waits to publish
  EXPECT_EQ(StatusOf(*cache_, "PIT").state, RegionState::kLoading);
  int waits = 0;
  on_wait_ = [&](const std::string& city) {
    ++waits;
    gate_.Release(city);
  };
  absl::StatusOr<std::shared_ptr<const MapRegion>> reloaded = cache_->Get("PIT", Soon());
  ASSERT_TRUE(reloaded.ok()) << reloaded.status();
  EXPECT_EQ(waits, 1);
  EXPECT_EQ((*reloaded)->version, 2);
  EXPECT_EQ((*reloaded)->source_sha256, *FileSha256Hex(kPittsburghB));
}

// Load while a load of the same city is in progress (it read the file before the change) loads
// again, and answers for that load.
TEST_F(RegionCacheOrderTest, LoadDuringALoadInProgressReadsTheFileAsItIsNow) {
  const std::filesystem::path pit = Copy(kPittsburghA);
  Create(OptionsFor({{"PIT", pit}}));
  EXPECT_EQ(cache_->Get("PIT", absl::InfinitePast()).status().code(),
            absl::StatusCode::kUnavailable);
  ASSERT_TRUE(gate_.AwaitRead("PIT", 1));  // the first load has read the old bytes
  std::filesystem::copy_file(kPittsburghB, pit, std::filesystem::copy_options::overwrite_existing);
  on_wait_ = [this](const std::string& city) { gate_.Release(city, 2); };
  ASSERT_TRUE(cache_->Load("PIT").ok());
  const RegionStatus status = StatusOf(*cache_, "PIT");
  EXPECT_EQ(status.state, RegionState::kReady);
  EXPECT_EQ(status.version, 2);
  EXPECT_EQ(status.source_sha256, *FileSha256Hex(kPittsburghB)) << "Load answered the old load";
}

TEST_F(RegionCacheOrderTest, LoadReportsTheFailureOfItsOwnLoad) {
  const std::filesystem::path pit = Copy(kPittsburghA);
  Create(OptionsFor({{"PIT", pit}}));
  EXPECT_EQ(cache_->Get("PIT", absl::InfinitePast()).status().code(),
            absl::StatusCode::kUnavailable);
  ASSERT_TRUE(gate_.AwaitRead("PIT", 1));
  std::ofstream(pit, std::ios::trunc) << "<osm version=\"0.6\"><node id=\"1\" lat=";
  on_wait_ = [this](const std::string& city) { gate_.Release(city, 2); };
  const absl::Status loaded = cache_->Load("PIT");
  EXPECT_EQ(loaded.code(), absl::StatusCode::kFailedPrecondition) << loaded;
  EXPECT_THAT(std::string(loaded.message()), ::testing::HasSubstr("reload failed"));
}

// While one call waits for a load, the next one (max_waiters = 1) answers UNAVAILABLE at once
// rather than blocking a second prepare thread; the first still gets the region.
TEST_F(RegionCacheOrderTest, AtMostMaxWaitersCallsWaitForLoads) {
  RegionCacheOptions options = OptionsFor({{"PIT", kPittsburghA}, {"MIA", kMiamiSmall}});
  options.max_waiters = 1;
  Create(options);
  hivt::Notification first_waits;
  int waits = 0;
  on_wait_ = [&](const std::string& city) {
    if (++waits == 1) {
      first_waits.Notify();
    } else {
      gate_.Release(city);  // a second waiter: let the load end, so that the test fails, not hangs
    }
  };
  absl::StatusOr<std::shared_ptr<const MapRegion>> first;
  std::thread waiter([&] { first = cache_->Get("PIT", Soon()); });
  EXPECT_TRUE(first_waits.WaitForNotificationWithTimeout(kSafetyNet));
  const absl::Time start = absl::Now();
  absl::StatusOr<std::shared_ptr<const MapRegion>> second = cache_->Get("PIT", Soon());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable) << second.status();
  EXPECT_THAT(std::string(second.status().message()), ::testing::HasSubstr("max_waiters"));
  EXPECT_LT(absl::Now() - start, absl::Seconds(30)) << "answered without waiting";
  EXPECT_EQ(cache_->Get("MIA", absl::InfinitePast()).status().code(),
            absl::StatusCode::kUnavailable);  // another city: queued behind PIT, not waited for
  gate_.Release("PIT");
  waiter.join();
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ(waits, 1);
}

TEST_F(RegionCacheOrderTest, NoWaitersAllowedAnswersUnavailableAtOnce) {
  RegionCacheOptions options = OptionsFor({{"PIT", kPittsburghA}});
  options.max_waiters = 0;
  Create(options);
  int waits = 0;
  on_wait_ = [&](const std::string& city) {
    ++waits;
    gate_.Release(city);
  };
  EXPECT_EQ(cache_->Get("PIT", Soon()).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(waits, 0);
}

// Shutdown ends the waits of Get and Load while the load still runs, so that the threads
// calling them can be joined; later calls are turned away.
TEST_F(RegionCacheOrderTest, ShutdownEndsEveryWait) {
  Create(OptionsFor({{"PIT", kPittsburghA}}));
  hivt::Mutex mu;
  int waits = 0;
  on_wait_ = [&](const std::string&) {
    hivt::MutexLock lock(&mu);
    ++waits;
  };
  absl::StatusOr<std::shared_ptr<const MapRegion>> got;
  absl::Status loaded;
  std::thread getter([&] { got = cache_->Get("PIT", absl::InfiniteFuture()); });
  {
    hivt::MutexLock lock(&mu);
    EXPECT_TRUE(mu.AwaitWithDeadline([&]() ABSL_NO_THREAD_SAFETY_ANALYSIS { return waits >= 1; },
                                     absl::Now() + kSafetyNet));
  }
  std::thread loader([&] { loaded = cache_->Load("PIT"); });
  {
    hivt::MutexLock lock(&mu);
    EXPECT_TRUE(mu.AwaitWithDeadline([&]() ABSL_NO_THREAD_SAFETY_ANALYSIS { return waits >= 2; },
                                     absl::Now() + kSafetyNet));
  }
  cache_->Shutdown();
  getter.join();
  loader.join();
  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnavailable) << got.status();
  EXPECT_EQ(loaded.code(), absl::StatusCode::kUnavailable) << loaded;
  EXPECT_EQ(cache_->Get("PIT", Soon()).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(cache_->Load("PIT").code(), absl::StatusCode::kUnavailable);
}

// A region whose file is a tiled store (hivt-map build): opened without a rebuild, served tile by
// tile with the whole-region segments, listed with its tiles, refused in another frame, and
// reloaded when the store is rebuilt.
TEST(RegionCacheTest, ATiledStoreServesTheWholeRegionsLanesAndIsReloadedWhenRebuilt) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "hivt_region_cache_tiled_pit";
  std::filesystem::remove_all(dir);
  TiledLaneStoreBuildOptions build;
  build.name = "PIT";
  build.tile_size_m = 200.0;
  build.region = RegionCacheOptions().region;
  const geo::CityFrameParams pit = *geo::FindAv2CityFrame("PIT");
  ASSERT_TRUE(BuildTiledLaneStore(kPittsburgh, pit, build, dir).ok());

  auto cache = RegionCache::Create(OptionsFor({{"PIT", dir}}), nullptr);
  ASSERT_TRUE(cache.ok()) << cache.status();
  ASSERT_TRUE((*cache)->Area("PIT").has_value()) << "the store's header states its area";
  absl::StatusOr<std::shared_ptr<const MapRegion>> tiled = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(tiled.ok()) << tiled.status();
  ASSERT_NE((*tiled)->store, nullptr);
  absl::StatusOr<std::shared_ptr<const MapRegion>> whole =
      LoadOsmRegion(kPittsburgh, "PIT", pit, RegionCacheOptions().region);
  ASSERT_TRUE(whole.ok()) << whole.status();
  EXPECT_EQ((*tiled)->num_segments(), (*whole)->num_segments());
  EXPECT_EQ((*tiled)->source_sha256, (*whole)->source_sha256);
  const std::vector<LaneSegment> all = (*whole)->index.AllSegments();
  ASSERT_FALSE(all.empty());
  for (size_t i = 0; i < all.size(); i += all.size() / 40 + 1) {
    const std::vector<Point2> points = {all[i].start_city_m};
    absl::StatusOr<std::vector<LaneSegment>> got = (*tiled)->lanes().LaneSegmentsNear(points, 150);
    absl::StatusOr<std::vector<LaneSegment>> want = (*whole)->lanes().LaneSegmentsNear(points, 150);
    ASSERT_TRUE(got.ok() && want.ok());
    ASSERT_EQ(got->size(), want->size()) << "segment " << i;
    for (size_t k = 0; k < got->size(); ++k) {
      EXPECT_EQ((*got)[k].polyline_id, (*want)[k].polyline_id);
      EXPECT_EQ((*got)[k].segment_index, (*want)[k].segment_index);
      EXPECT_EQ((*got)[k].start_city_m.x_m, (*want)[k].start_city_m.x_m);
      EXPECT_EQ((*got)[k].end_city_m.y_m, (*want)[k].end_city_m.y_m);
      EXPECT_EQ((*got)[k].is_intersection, (*want)[k].is_intersection);
    }
  }
  const RegionStatus listed = StatusOf(**cache, "PIT");
  EXPECT_EQ(listed.state, RegionState::kReady);
  EXPECT_GT(listed.tiles_total, 4);
  EXPECT_GT(listed.tiles_mapped, 0);
  EXPECT_EQ(listed.lane_segments, (*whole)->num_segments());

  // Rebuilt in place: the next Get queues a reload and, once it is done, serves version 2.
  ASSERT_TRUE(BuildTiledLaneStore(kPittsburgh, pit, build, dir).ok());
  ASSERT_TRUE((*cache)->Load("PIT").ok());
  absl::StatusOr<std::shared_ptr<const MapRegion>> reloaded = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(reloaded.ok()) << reloaded.status();
  EXPECT_EQ((*reloaded)->version, 2);
  EXPECT_NE((*reloaded)->store->Info().store_version, (*tiled)->store->Info().store_version);

  // A store built in another frame is that region's failure, with the reason.
  auto elsewhere =
      RegionCache::Create(OptionsFor({{"bloomfield", dir, BloomfieldFrame()}}), nullptr);
  ASSERT_TRUE(elsewhere.ok()) << elsewhere.status();
  const absl::Status refused = (*elsewhere)->Get("bloomfield", Soon()).status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition) << refused;
  EXPECT_THAT(std::string(refused.message()), ::testing::HasSubstr("rebuild it with that frame"));
}

}  // namespace
}  // namespace hivt::map
