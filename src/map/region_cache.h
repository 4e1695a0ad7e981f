// RegionCache: region name -> immutable OSM region (lane polylines + lane index in the region's
// frame), loaded off the request path on first use or at start, held within a memory budget (least
// recently used evicted), and reloaded when its file changes. A reload swaps the pointer: requests
// keep the version they got. It also says where each region serves (RegionLocator), from the
// files' stated bounds read at start, so that scenes sent in WGS84 find their region.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "common/mutex.h"
#include "geo/city_frame.h"
#include "map/osm_region.h"
#include "map/region_area.h"

namespace hivt::map {

struct RegionConfig {
  RegionConfig() = default;
  RegionConfig(std::string name_in, std::filesystem::path osm_path_in,
               std::optional<geo::CityFrameParams> frame_in = std::nullopt)
      : name(std::move(name_in)), osm_path(std::move(osm_path_in)), frame(std::move(frame_in)) {}

  std::string name;  // an AV2 code ("PIT") or a region name (ValidateRegionName)
  // .osm, .osm.bz2, .osm.gz or .osm.pbf, loaded whole; or the directory of a tiled store
  // (hivt-map build), whose tiles are mapped as scenes touch them.
  std::filesystem::path osm_path;
  // The region's frame: required for a named region, pinned so that an edit of the extract never
  // moves it; an AV2 code has its AV2 frame (a frame given must be that one).
  std::optional<geo::CityFrameParams> frame;
};

// Seams for tests, to order a load against the calls that wait for it. Empty in production.
struct RegionCacheTestHooks {
  // On the loader thread, after a file was read and its region built, before it is published.
  std::function<void(const std::string& name)> before_publish;
  // On the calling thread, under the cache's lock, as Get or Load starts to wait for a load; it
  // must not call back into the cache.
  std::function<void(const std::string& name)> on_wait;
};

struct RegionCacheOptions {
  std::vector<RegionConfig> regions;
  // Regions loaded whole: least recently used evicted beyond. Each tiled store maps its tiles
  // within a budget of this size of its own.
  int64_t memory_budget_bytes = int64_t{1} << 30;
  bool preload = false;          // load every region at start (in the background)
  bool reload_on_change = true;  // watch each file's size and mtime
  // How many Get calls may block waiting for a load at once, over all regions. The callers are
  // prepare threads: the ones beyond get "still loading" UNAVAILABLE at once instead of tying up
  // the pool that every other scene needs. 0: never wait.
  int max_waiters = 1;
  OsmRegionOptions region;  // how each file is read; the tools read theirs with the same
  // How a region's file becomes its lanes, on the loader thread, instead of as OSM: the cache of
  // preloaded Lanelet2 maps loads each with LoadLanelet2Region. Such regions' areas come from
  // their first load, so they are all loaded at start.
  std::function<absl::StatusOr<std::shared_ptr<const MapRegion>>(const RegionConfig& config,
                                                                 int64_t version)>
      load;
  RegionCacheTestHooks test_hooks;
  absl::Status Validate() const;
};

enum class RegionState { kAbsent, kLoading, kReady, kFailed };

struct RegionStatus {
  std::string name;
  geo::CityFrameParams frame;
  std::optional<RegionArea> area;  // unknown until loaded for a file that states no bounds
  RegionState state = RegionState::kAbsent;
  std::string reason;  // why the last load failed
  std::filesystem::path source_path;
  std::string source_sha256;
  int64_t version = 0;
  int64_t lane_segments = 0;
  int64_t resident_bytes = 0;  // a tiled store: its mapped tiles' resident bytes besides
  int64_t tiles_total = 0;     // a tiled store; 0 for a file loaded whole
  int64_t tiles_mapped = 0;
};

// What the cache reports, for metrics and health. OnLookup runs on the calling thread outside
// the cache's lock; the others run on the loader thread under it, before any waiter wakes, so
// they must not call back into the cache.
class RegionCacheObserver {
 public:
  virtual ~RegionCacheObserver() = default;
  virtual void OnLookup(const std::string& name, bool hit) = 0;
  virtual void OnLoaded(const std::string& name, const absl::Status& status, double seconds) = 0;
  virtual void OnEvicted(const std::string& name) = 0;
  virtual void OnResidentBytes(int64_t bytes) = 0;
};

// Thread-safe. One loader thread loads regions one at a time; Get never parses a file itself.
class RegionCache : public RegionDirectory {
 public:
  // Fails on invalid options: a bad or repeated region name, a named region without a frame, an
  // AV2 code with another frame. Reads each file's header for its bounds; a file that states none
  // is loaded at once, so that its area is known. `observer` may be null; it must outlive the
  // cache.
  static absl::StatusOr<std::unique_ptr<RegionCache>> Create(const RegionCacheOptions& options,
                                                             RegionCacheObserver* observer);
  ~RegionCache() override;  // Shutdown(), then stops the loader after the load in progress

  // The ready region `name`. A region that is absent, evicted or whose file changed is
  // queued for loading; the call waits until `deadline` for a first version (a reload keeps
  // answering with the old version) if fewer than `max_waiters` calls wait already.
  // NOT_FOUND for a name without a configured region, UNAVAILABLE while still loading (at the
  // deadline, when enough calls wait already, or once the cache shuts down),
  // FAILED_PRECONDITION when the load failed (with the reason; the next Get retries once the
  // file changes).
  absl::StatusOr<std::shared_ptr<const MapRegion>> Get(const std::string& name,
                                                       absl::Time deadline);

  // Loads (or reloads) the file as it is now and waits for that load, also when another load of
  // the region is in progress; the status of that load. NOT_FOUND for an unknown name,
  // UNAVAILABLE once the cache shuts down.
  absl::Status Load(const std::string& name);

  // Ends every wait in Get and Load (they answer UNAVAILABLE), and turns later calls away; no
  // queued load starts any more. Call it before stopping the threads that call Get.
  void Shutdown();

  // Every configured region, by name.
  std::vector<RegionStatus> List();

  // RegionDirectory. Frames are fixed at Create; areas come from the files' stated bounds, else
  // from their first load.
  std::optional<geo::CityFrameParams> Frame(const std::string& name) const override;
  std::optional<RegionArea> Area(const std::string& name) override;
  std::optional<std::string> Find(const geo::LonLat& point) override;

 private:
  struct Slot {
    RegionConfig config;  // with its frame filled in
    std::optional<RegionArea> area;
    RegionState state = RegionState::kAbsent;
    std::string reason;
    std::shared_ptr<const MapRegion> region;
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
  absl::StatusOr<std::shared_ptr<const MapRegion>> LoadRegion(const RegionConfig& config,
                                                              const std::string& name,
                                                              int64_t version) const;
  void EnqueueLocked(const std::string& code, Slot& slot) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  bool FileChangedLocked(const Slot& slot) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  std::vector<std::string> EvictOverBudgetLocked(const std::string& keep)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  int64_t ResidentBytesLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void RebuildLocatorLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const RegionCacheOptions options_;
  RegionCacheObserver* const observer_;
  hivt::Mutex mu_;  // Guards the slots and the queue; never held while a file is read.
  std::map<std::string, Slot> slots_ ABSL_GUARDED_BY(mu_);  // by name
  std::map<std::string, geo::CityFrameParams> frames_;      // by name; const after Create
  RegionLocator locator_ ABSL_GUARDED_BY(mu_);
  std::vector<std::string> queue_ ABSL_GUARDED_BY(mu_);
  int64_t tick_ ABSL_GUARDED_BY(mu_) = 0;
  int waiters_ ABSL_GUARDED_BY(mu_) = 0;  // Get calls blocked on a load now
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::thread loader_;
};

absl::string_view RegionStateName(RegionState state);

}  // namespace hivt::map
