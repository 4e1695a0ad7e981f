#include "map/region_cache.h"

#include <fstream>

#include <absl/time/clock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "common/sha256.h"

namespace hivt::map {
namespace {

const std::filesystem::path kPittsburgh = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";
const std::filesystem::path kMiami = SourceDir() / "data/osm/mia_edgewater.navmap.osm";

absl::Time Soon() { return absl::Now() + absl::Seconds(60); }  // safety net, never reached

std::filesystem::path TempCopy(const std::filesystem::path& source, const std::string& name) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "hivt_region_cache";
  std::filesystem::create_directories(dir);
  const std::filesystem::path copy = dir / name;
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

TEST(RegionCacheTest, LoadsARegionOnFirstUseAndServesItFromMemoryAfterwards) {
  CountingObserver observer;
  auto cache = RegionCache::Create(OptionsFor({{"PIT", kPittsburgh}}), &observer);
  ASSERT_TRUE(cache.ok()) << cache.status();
  EXPECT_EQ((*cache)->List()[0].state, RegionState::kAbsent);
  absl::StatusOr<std::shared_ptr<const OsmRegion>> first = (*cache)->Get("pittsburgh", Soon());
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ((*first)->version, 1);
  EXPECT_GT((*first)->index.num_segments(), 100);
  EXPECT_EQ((*first)->source_sha256, *FileSha256Hex(kPittsburgh));  // the bytes it was built from
  absl::StatusOr<std::shared_ptr<const OsmRegion>> second = (*cache)->Get("PIT", Soon());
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

TEST(RegionCacheTest, ABrokenFileFailsThatRegionWithTheReasonAndLeavesOthersServing) {
  const std::filesystem::path broken =
      std::filesystem::temp_directory_path() / "hivt_region_cache_broken.osm";
  std::ofstream(broken) << "<osm version=\"0.6\"><node id=\"1\" lat=";  // truncated XML
  auto cache = RegionCache::Create(OptionsFor({{"MIA", broken}, {"PIT", kPittsburgh}}), nullptr);
  ASSERT_TRUE(cache.ok());
  absl::StatusOr<std::shared_ptr<const OsmRegion>> miami = (*cache)->Get("MIA", Soon());
  EXPECT_EQ(miami.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(miami.status().message().find("hivt_region_cache_broken.osm"), std::string::npos)
      << miami.status();
  EXPECT_TRUE((*cache)->Get("PIT", Soon()).ok());
  for (const RegionStatus& status : (*cache)->List()) {
    if (status.city_code == "MIA") {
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

TEST(RegionCacheTest, ReloadsAChangedFileWhileEarlierRequestsKeepTheirVersion) {
  const std::filesystem::path file = TempCopy(kPittsburgh, "pit.osm");
  auto cache = RegionCache::Create(OptionsFor({{"PIT", file}}), nullptr);
  ASSERT_TRUE(cache.ok());
  absl::StatusOr<std::shared_ptr<const OsmRegion>> old_version = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(old_version.ok());
  std::filesystem::copy_file(kMiami, file, std::filesystem::copy_options::overwrite_existing);
  ASSERT_TRUE((*cache)->Load("PIT").ok());
  absl::StatusOr<std::shared_ptr<const OsmRegion>> new_version = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(new_version.ok());
  EXPECT_EQ((*new_version)->version, 2);
  EXPECT_NE((*new_version)->source_sha256, (*old_version)->source_sha256);
  EXPECT_EQ((*old_version)->version, 1) << "a request's region never changes under it";
  EXPECT_GT((*old_version)->index.num_segments(), 0);
}

TEST(RegionCacheTest, EvictsTheLeastRecentlyUsedRegionOverBudget) {
  RegionCacheOptions options = OptionsFor({{"PIT", kPittsburgh}, {"MIA", kMiami}});
  options.memory_budget_bytes = 1;  // room for the newest region only
  // No observer: its callbacks run on the loader thread after Get has returned.
  auto cache = RegionCache::Create(options, nullptr);
  ASSERT_TRUE(cache.ok());
  ASSERT_TRUE((*cache)->Get("PIT", Soon()).ok());
  ASSERT_TRUE((*cache)->Get("MIA", Soon()).ok());
  for (const RegionStatus& status : (*cache)->List()) {
    EXPECT_EQ(status.state, status.city_code == "MIA" ? RegionState::kReady : RegionState::kAbsent)
        << status.city_code;
  }
  EXPECT_TRUE((*cache)->Get("PIT", Soon()).ok()) << "an evicted region loads again on use";
}

TEST(RegionCacheTest, PreloadLoadsEveryRegionAtStart) {
  RegionCacheOptions options = OptionsFor({{"PIT", kPittsburgh}});
  options.preload = true;
  auto cache = RegionCache::Create(options, nullptr);
  ASSERT_TRUE(cache.ok());
  ASSERT_TRUE((*cache)->Load("PIT").ok());
  EXPECT_EQ((*cache)->List()[0].state, RegionState::kReady);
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

}  // namespace
}  // namespace hivt::map
