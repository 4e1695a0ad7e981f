// RegionCache: city -> immutable OSM region (lane polylines + lane index), loaded off the request
// path on first use or at start, held within a memory budget (least recently used evicted), and
// reloaded when its file changes. A reload swaps the pointer: requests keep the version they got.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "common/mutex.h"
#include "map/osm_region.h"

namespace hivt::map {

struct RegionConfig {
  std::string city_code;           // AV2 city code ("PIT") or name ("pittsburgh")
  std::filesystem::path osm_path;  // .osm, .osm.bz2, .osm.gz or .osm.pbf
};

// Seams for tests, to order a load against the calls that wait for it. Empty in production.
struct RegionCacheTestHooks {
  // On the loader thread, after a file was read and its region built, before it is published.
  std::function<void(const std::string& city_code)> before_publish;
  // On the calling thread, under the cache's lock, as Get or Load starts to wait for a load; it
  // must not call back into the cache.
  std::function<void(const std::string& city_code)> on_wait;
};

struct RegionCacheOptions {
  std::vector<RegionConfig> regions;
  int64_t memory_budget_bytes = int64_t{1} << 30;  // resident regions; LRU evicted beyond
  bool preload = false;                            // load every region at start (in the background)
  bool reload_on_change = true;                    // watch each file's size and mtime
  // How many Get calls may block waiting for a load at once, over all regions. The callers are
  // prepare threads: the ones beyond get "still loading" UNAVAILABLE at once instead of tying up
  // the pool that every other scene needs. 0: never wait.
  int max_waiters = 1;
  OsmRegionOptions region;  // how each file is read; the tools read theirs with the same
  RegionCacheTestHooks test_hooks;
  absl::Status Validate() const;
};

enum class RegionState { kAbsent, kLoading, kReady, kFailed };

struct RegionStatus {
  std::string city_code;
  RegionState state = RegionState::kAbsent;
  std::string reason;  // why the last load failed
  std::filesystem::path source_path;
  std::string source_sha256;
  int64_t version = 0;
  int64_t lane_segments = 0;
  int64_t resident_bytes = 0;
};

// What the cache reports, for metrics and health. OnLookup runs on the calling thread outside
// the cache's lock; the others run on the loader thread under it, before any waiter wakes, so
// they must not call back into the cache.
class RegionCacheObserver {
 public:
  virtual ~RegionCacheObserver() = default;
  virtual void OnLookup(const std::string& city_code, bool hit) = 0;
  virtual void OnLoaded(const std::string& city_code, const absl::Status& status,
                        double seconds) = 0;
  virtual void OnEvicted(const std::string& city_code) = 0;
  virtual void OnResidentBytes(int64_t bytes) = 0;
};

// Thread-safe. One loader thread loads regions one at a time; Get never parses a file itself.
class RegionCache {
 public:
  // Fails on invalid options or an unknown city code. `observer` may be null; it must outlive
  // the cache.
  static absl::StatusOr<std::unique_ptr<RegionCache>> Create(const RegionCacheOptions& options,
                                                             RegionCacheObserver* observer);
  ~RegionCache();  // Shutdown(), then stops the loader after the load in progress

  // The ready region of `city_code`. A city that is absent, evicted or whose file changed is
  // queued for loading; the call waits until `deadline` for a first version (a reload keeps
  // answering with the old version) if fewer than `max_waiters` calls wait already.
  // NOT_FOUND for a city without a configured region, UNAVAILABLE while still loading (at the
  // deadline, when enough calls wait already, or once the cache shuts down),
  // FAILED_PRECONDITION when the load failed (with the reason; the next Get retries once the
  // file changes).
  absl::StatusOr<std::shared_ptr<const OsmRegion>> Get(const std::string& city_code,
                                                       absl::Time deadline);

  // Loads (or reloads) the file as it is now and waits for that load, also when another load of
  // the city is in progress; the status of that load. UNAVAILABLE once the cache shuts down.
  absl::Status Load(const std::string& city_code);

  // Ends every wait in Get and Load (they answer UNAVAILABLE), and turns later calls away; no
  // queued load starts any more. Call it before stopping the threads that call Get.
  void Shutdown();

  // Every configured region, by city code.
  std::vector<RegionStatus> List();

 private:
  struct Slot {
    RegionConfig config;
    RegionState state = RegionState::kAbsent;
    std::string reason;
    std::shared_ptr<const OsmRegion> region;
    int64_t next_version = 1;
    std::filesystem::file_time_type loaded_mtime;
    uintmax_t loaded_size = 0;
    bool queued = false;   // in queue_, not started yet
    bool loading = false;  // the loader reads it now
    int64_t loads_started = 0;
    int64_t loads_finished = 0;
    absl::Status last_load;  // of the latest finished load
    int64_t last_used = 0;   // LRU clock tick
  };

  RegionCache(const RegionCacheOptions& options, RegionCacheObserver* observer);
  void LoaderLoop();
  void EnqueueLocked(const std::string& code, Slot& slot) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  bool FileChangedLocked(const Slot& slot) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  std::vector<std::string> EvictOverBudgetLocked(const std::string& keep)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  int64_t ResidentBytesLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const RegionCacheOptions options_;
  RegionCacheObserver* const observer_;
  hivt::Mutex mu_;  // Guards the slots and the queue; never held while a file is read.
  std::map<std::string, Slot> slots_ ABSL_GUARDED_BY(mu_);  // by canonical city code
  std::vector<std::string> queue_ ABSL_GUARDED_BY(mu_);
  int64_t tick_ ABSL_GUARDED_BY(mu_) = 0;
  int waiters_ ABSL_GUARDED_BY(mu_) = 0;  // Get calls blocked on a load now
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::thread loader_;
};

absl::string_view RegionStateName(RegionState state);

}  // namespace hivt::map
