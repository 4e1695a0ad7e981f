#include "map/region_cache.h"

#include <fstream>
#include <map>
#include <thread>

#include <absl/time/clock.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/mutex.h"
#include "common/paths.h"
#include "common/sha256.h"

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
    if (status.city_code == city) return status;
  }
  return RegionStatus{};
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

// Get notices the change by itself (no Load): it keeps answering the loaded version while the
// reload runs in the background, then the new one.
TEST(RegionCacheTest, GetReloadsAChangedFileWhileEarlierRequestsKeepTheirVersion) {
  const std::filesystem::path file = TempCopy(kPittsburghA, "get_reloads_pit.osm");
  LoadWatcher watcher;
  auto cache = RegionCache::Create(OptionsFor({{"PIT", file}}), &watcher);
  ASSERT_TRUE(cache.ok());
  absl::StatusOr<std::shared_ptr<const OsmRegion>> old_version = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(old_version.ok());
  ASSERT_TRUE(watcher.AwaitLoads(1));
  std::filesystem::copy_file(kPittsburghB, file, std::filesystem::copy_options::overwrite_existing);
  absl::StatusOr<std::shared_ptr<const OsmRegion>> during = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(during.ok()) << during.status();
  EXPECT_EQ((*during)->version, 1) << "the reload runs in the background";
  ASSERT_TRUE(watcher.AwaitLoads(2)) << "the changed file was not reloaded";
  absl::StatusOr<std::shared_ptr<const OsmRegion>> new_version = (*cache)->Get("PIT", Soon());
  ASSERT_TRUE(new_version.ok());
  EXPECT_EQ((*new_version)->version, 2);
  EXPECT_EQ((*new_version)->source_sha256, *FileSha256Hex(kPittsburghB));
  EXPECT_EQ((*old_version)->version, 1) << "a request's region never changes under it";
  EXPECT_EQ((*old_version)->source_sha256, *FileSha256Hex(kPittsburghA));
  EXPECT_GT((*old_version)->index.num_segments(), 0);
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
      ASSERT_TRUE((*measure)->Get(region.city_code, Soon()).ok()) << region.city_code;
    }
    for (const RegionStatus& status : (*measure)->List()) {
      ASSERT_GT(status.resident_bytes, 1) << status.city_code;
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
    EXPECT_NE(status.state, RegionState::kAbsent) << status.city_code << ": queued at start";
  }
  ASSERT_TRUE(watcher.AwaitLoads(2)) << "preload did not load every region";
  for (const RegionStatus& status : (*cache)->List()) {
    EXPECT_EQ(status.state, RegionState::kReady) << status.city_code;
    EXPECT_EQ(status.version, 1) << status.city_code;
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
  absl::StatusOr<std::shared_ptr<const OsmRegion>> first = cache_->Get("PIT", Soon());
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ(cache_->Get("MIA", absl::InfinitePast()).status().code(),
            absl::StatusCode::kUnavailable);  // queued, not waited for
  ASSERT_TRUE(gate_.AwaitRead("MIA", 1));
  std::filesystem::copy_file(kPittsburghB, pit, std::filesystem::copy_options::overwrite_existing);
  absl::StatusOr<std::shared_ptr<const OsmRegion>> during = cache_->Get("PIT", Soon());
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
  absl::StatusOr<std::shared_ptr<const OsmRegion>> reloaded = cache_->Get("PIT", Soon());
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
  absl::StatusOr<std::shared_ptr<const OsmRegion>> first;
  std::thread waiter([&] { first = cache_->Get("PIT", Soon()); });
  EXPECT_TRUE(first_waits.WaitForNotificationWithTimeout(kSafetyNet));
  const absl::Time start = absl::Now();
  absl::StatusOr<std::shared_ptr<const OsmRegion>> second = cache_->Get("PIT", Soon());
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
  absl::StatusOr<std::shared_ptr<const OsmRegion>> got;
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

}  // namespace
}  // namespace hivt::map
