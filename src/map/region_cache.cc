#include "map/region_cache.h"

#include <algorithm>
#include <exception>
#include <system_error>
#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "geo/city_frame.h"

namespace hivt::map {
namespace {

// A region's file is a tiled store when it is a directory (hivt-map build writes one).
bool IsTiledStore(const std::filesystem::path& path) {
  std::error_code error;
  return std::filesystem::is_directory(path, error);
}

// The file whose size and time tell a change: the store's one file, or the extract itself.
std::filesystem::path WatchedFile(const std::filesystem::path& path) {
  return IsTiledStore(path) ? TiledLaneStore::StoreFile(path) : path;
}

}  // namespace

// On the loader thread: an exception (an allocation for a region too large) fails this load,
// like any other reason, instead of ending the thread and the process with it.
absl::StatusOr<std::shared_ptr<const MapRegion>> RegionCache::LoadRegion(const RegionConfig& config,
                                                                         const std::string& name,
                                                                         int64_t version) const {
  try {
    if (options_.load) return options_.load(config, version);
    if (IsTiledStore(config.osm_path)) {
      return OpenTiledRegion(config.osm_path, name, *config.frame,
                             TiledLaneStoreOptions{options_.memory_budget_bytes}, version);
    }
    return LoadOsmRegion(config.osm_path, name, *config.frame, options_.region, version);
  } catch (const std::exception& e) {
    return absl::ResourceExhaustedError(
        absl::StrCat(config.osm_path.string(), ": loading the region failed: ", e.what()));
  }
}

absl::string_view RegionStateName(RegionState state) {
  switch (state) {
    case RegionState::kAbsent:
      return "absent";
    case RegionState::kLoading:
      return "loading";
    case RegionState::kReady:
      return "ready";
    case RegionState::kFailed:
      return "failed";
  }
  return "absent";
}

absl::Status RegionCacheOptions::Validate() const {
  if (memory_budget_bytes <= 0) {
    return absl::InvalidArgumentError("regions.memory_budget_mb: must be positive");
  }
  if (max_waiters < 0) {
    return absl::InvalidArgumentError("regions.max_waiters: must not be negative");
  }
  return region.Validate();
}

RegionCache::RegionCache(const RegionCacheOptions& options, RegionCacheObserver* observer)
    : options_(options), observer_(observer) {}

absl::StatusOr<std::unique_ptr<RegionCache>> RegionCache::Create(const RegionCacheOptions& options,
                                                                 RegionCacheObserver* observer) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<RegionCache> cache(new RegionCache(options, observer));
  {
    hivt::MutexLock lock(&cache->mu_);
    for (size_t i = 0; i < options.regions.size(); ++i) {
      RegionConfig config = options.regions[i];
      const std::string field = absl::StrCat("regions[", i, "]");
      HIVT_RETURN_IF_ERROR(ValidateRegionName(config.name, field + ".name"));
      absl::StatusOr<geo::CityFrameParams> av2 = geo::FindAv2CityFrame(config.name);
      if (av2.ok()) {
        if (config.frame && !geo::SameGrid(*config.frame, *av2)) {
          return absl::InvalidArgumentError(
              absl::StrCat(field, ".frame: ", config.name,
                           " is an AV2 city, served in its AV2 frame; leave "
                           "its frame out"));
        }
        config.frame = *av2;
      } else if (!config.frame) {
        return absl::InvalidArgumentError(absl::StrCat(
            field, ".frame: required for the region ", config.name,
            " ({utm_zone, origin_lat, origin_lon}, pinned so that an edit of the extract never "
            "moves it; `hivt-map frame --osm FILE` prints one)"));
      }
      config.frame->code = config.name;
      if (cache->slots_.count(config.name) > 0) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".name: a second region named ", config.name));
      }
      cache->frames_[config.name] = *config.frame;
      Slot& slot = cache->slots_[config.name];
      slot.config = std::move(config);
    }
    for (auto& [name, slot] : cache->slots_) {
      // An unreadable file is not an error here: its load fails with the reason, and only its
      // region is FAILED.
      bool area_unknown = false;
      if (options.load) {
        area_unknown = true;
      } else if (IsTiledStore(slot.config.osm_path)) {
        absl::StatusOr<TiledLaneStoreInfo> info = TiledLaneStore::ReadInfo(slot.config.osm_path);
        if (info.ok()) slot.area = info->area;
      } else {
        absl::StatusOr<std::optional<LonLatBox>> bounds = ReadOsmFileBounds(slot.config.osm_path);
        if (bounds.ok() && *bounds) slot.area = AreaOfBox(**bounds);
        area_unknown = bounds.ok() && !*bounds;
      }
      if (options.preload || area_unknown) cache->EnqueueLocked(name, slot);
    }
    cache->RebuildLocatorLocked();
  }
  cache->loader_ = std::thread([raw = cache.get()] { raw->LoaderLoop(); });
  return cache;
}

RegionCache::~RegionCache() {
  Shutdown();
  if (loader_.joinable()) loader_.join();
}

void RegionCache::Shutdown() {
  hivt::MutexLock lock(&mu_);
  stopping_ = true;  // every wait's condition includes it
}

void RegionCache::EnqueueLocked(const std::string& code, Slot& slot) {
  // Also when a load is queued already: a slot evicted after its reload was queued has no region
  // and must read as loading, so that Get waits for that reload.
  if (slot.region == nullptr) slot.state = RegionState::kLoading;
  if (slot.queued) return;
  slot.queued = true;
  queue_.push_back(code);
}

bool RegionCache::FileChangedLocked(const Slot& slot) const {
  std::error_code error;
  const std::filesystem::path file = WatchedFile(slot.config.osm_path);
  const auto mtime = std::filesystem::last_write_time(file, error);
  if (error) return false;  // a vanished file keeps serving the loaded version
  const uintmax_t size = std::filesystem::file_size(file, error);
  return !error && (mtime != slot.loaded_mtime || size != slot.loaded_size);
}

void RegionCache::LoaderLoop() {
  for (;;) {
    std::string name;
    RegionConfig config;
    int64_t version = 0;
    std::filesystem::file_time_type mtime;
    uintmax_t size = 0;
    {
      hivt::MutexLock lock(&mu_);
      mu_.Await([this]() ABSL_NO_THREAD_SAFETY_ANALYSIS { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      name = queue_.front();
      queue_.erase(queue_.begin());
      Slot& slot = slots_.at(name);
      slot.queued = false;  // a Load from now on queues a load after this one
      slot.loading = true;
      ++slot.loads_started;
      config = slot.config;
      version = slot.next_version;
      std::error_code error;
      const std::filesystem::path file = WatchedFile(config.osm_path);
      mtime = std::filesystem::last_write_time(file, error);
      size = std::filesystem::file_size(file, error);
    }
    // Outside the lock.
    absl::StatusOr<std::shared_ptr<const MapRegion>> loaded = LoadRegion(config, name, version);
    if (options_.test_hooks.before_publish) options_.test_hooks.before_publish(name);
    hivt::MutexLock lock(&mu_);
    Slot& slot = slots_[name];
    slot.loading = false;
    ++slot.loads_finished;
    slot.last_load = loaded.status();
    slot.loaded_mtime = mtime;
    slot.loaded_size = size;
    std::vector<std::string> evicted;
    if (loaded.ok()) {
      slot.region = *loaded;
      slot.state = RegionState::kReady;
      slot.reason.clear();
      ++slot.next_version;
      slot.last_used = ++tick_;
      slot.area = slot.region->area;
      RebuildLocatorLocked();
      evicted = EvictOverBudgetLocked(name);
    } else if (slot.region == nullptr) {
      // A load queued meanwhile (the file changed again, or a Load) may still succeed.
      slot.state = slot.queued ? RegionState::kLoading : RegionState::kFailed;
      slot.reason = std::string(loaded.status().message());
    } else {
      slot.reason = absl::StrCat("reload failed, serving version ", slot.region->version, ": ",
                                 loaded.status().message());
    }
    // Reported before the lock is released, so that whoever waited for this load (Get, Load)
    // sees metrics and health that already include it.
    if (observer_ != nullptr) {
      observer_->OnLoaded(name, loaded.status(), loaded.ok() ? (*loaded)->load_seconds : 0.0);
      for (const std::string& gone : evicted) observer_->OnEvicted(gone);
      observer_->OnResidentBytes(ResidentBytesLocked());
    }
  }
}

std::vector<std::string> RegionCache::EvictOverBudgetLocked(const std::string& keep) {
  std::vector<std::string> evicted;
  while (ResidentBytesLocked() > options_.memory_budget_bytes) {
    Slot* oldest = nullptr;
    std::string oldest_code;
    for (auto& [code, slot] : slots_) {
      if (code == keep || slot.region == nullptr) continue;
      if (oldest == nullptr || slot.last_used < oldest->last_used) {
        oldest = &slot;
        oldest_code = code;
      }
    }
    if (oldest == nullptr) break;  // only the newest region is left: keep it over budget
    oldest->region.reset();
    // A region whose reload is queued or running comes back by itself: Get waits for it.
    oldest->state =
        oldest->queued || oldest->loading ? RegionState::kLoading : RegionState::kAbsent;
    evicted.push_back(oldest_code);
  }
  return evicted;
}

int64_t RegionCache::ResidentBytesLocked() const {
  int64_t total = 0;
  for (const auto& [code, slot] : slots_) {
    if (slot.region != nullptr) total += slot.region->resident_bytes;
  }
  return total;
}

absl::StatusOr<std::shared_ptr<const MapRegion>> RegionCache::Get(const std::string& name,
                                                                  absl::Time deadline) {
  const std::string& code = name;
  std::shared_ptr<const MapRegion> region;
  absl::Status status;
  bool hit = false;
  {
    hivt::MutexLock lock(&mu_);
    auto it = slots_.find(code);
    if (it == slots_.end()) {
      return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                       absl::StrCat("no OSM region is configured for ", name));
    }
    Slot& slot = it->second;
    if (stopping_) {
      return MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                       absl::StrCat("the OSM region of ", code, ": the region cache is shut down"));
    }
    // A load queued or running reads the file after this call, or has recorded what it read.
    const bool changed = options_.reload_on_change && slot.state != RegionState::kAbsent &&
                         !slot.queued && !slot.loading && FileChangedLocked(slot);
    if (slot.region == nullptr && slot.state != RegionState::kFailed) EnqueueLocked(code, slot);
    if (changed) EnqueueLocked(code, slot);
    hit = slot.region != nullptr;
    bool too_many_waiters = false;
    if (!hit && (slot.queued || slot.loading) && deadline > absl::Now()) {
      if (waiters_ >= options_.max_waiters) {
        too_many_waiters = true;
      } else {
        ++waiters_;
        if (options_.test_hooks.on_wait) options_.test_hooks.on_wait(code);
        mu_.AwaitWithDeadline(
            [this, &slot]() ABSL_NO_THREAD_SAFETY_ANALYSIS {
              return stopping_ || slot.region != nullptr || !(slot.queued || slot.loading);
            },
            deadline);
        --waiters_;
      }
    }
    if (slot.region != nullptr) {
      slot.last_used = ++tick_;
      region = slot.region;
    } else if (slot.state == RegionState::kFailed) {
      status =
          MakeError(absl::StatusCode::kFailedPrecondition, ErrorReason::kMapUnavailable,
                    absl::StrCat("the OSM region of ", code, " failed to load: ", slot.reason));
    } else if (stopping_) {
      status = MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                         absl::StrCat("the OSM region of ", code,
                                      " was still loading when the region cache shut down"));
    } else if (too_many_waiters) {
      status = MakeError(absl::StatusCode::kUnavailable, ErrorReason::kMapUnavailable,
                         absl::StrCat("the OSM region of ", code, " is still loading (", waiters_,
                                      " calls wait for OSM loads already, the most "
                                      "regions.max_waiters allows)"));
    } else {
      status = MakeError(absl::StatusCode::kUnavailable, ErrorReason::kMapUnavailable,
                         absl::StrCat("the OSM region of ", code, " is still loading"));
    }
  }
  if (observer_ != nullptr) observer_->OnLookup(code, hit);
  if (!status.ok()) return status;
  return region;
}

absl::Status RegionCache::Load(const std::string& name) {
  const std::string& code = name;
  hivt::MutexLock lock(&mu_);
  auto it = slots_.find(code);
  if (it == slots_.end()) {
    return absl::NotFoundError(absl::StrCat("no OSM region is configured for ", name));
  }
  Slot& slot = it->second;
  if (stopping_) {
    return absl::UnavailableError(absl::StrCat(code, ": the region cache is shut down"));
  }
  // The queued load, this call's or an earlier one's, starts after every load begun so far, so
  // it reads the file as it is now even when a load is in progress.
  EnqueueLocked(code, slot);
  const int64_t target = slot.loads_started + 1;
  if (options_.test_hooks.on_wait) options_.test_hooks.on_wait(code);
  mu_.Await([this, &slot, target]() ABSL_NO_THREAD_SAFETY_ANALYSIS {
    return stopping_ || slot.loads_finished >= target;
  });
  if (slot.loads_finished < target) {
    return absl::UnavailableError(
        absl::StrCat(code, ": the region cache shut down before the load finished"));
  }
  if (slot.last_load.ok()) return absl::OkStatus();
  return absl::FailedPreconditionError(slot.reason);
}

std::vector<RegionStatus> RegionCache::List() {
  hivt::MutexLock lock(&mu_);
  std::vector<RegionStatus> list;
  for (const auto& [code, slot] : slots_) {
    RegionStatus status;
    status.name = code;
    status.frame = *slot.config.frame;
    status.area = slot.area;
    status.state = slot.state;
    status.reason = slot.reason;
    status.source_path = slot.config.osm_path;
    if (slot.region != nullptr) {
      status.source_sha256 = slot.region->source_sha256;
      status.version = slot.region->version;
      status.lane_segments = slot.region->num_segments();
      status.resident_bytes = slot.region->resident_bytes;
      if (slot.region->store != nullptr) {
        const TiledLaneStoreUsage usage = slot.region->store->Usage();
        status.tiles_total = slot.region->store->Info().tiles_total;
        status.tiles_mapped = usage.tiles_mapped;
        status.resident_bytes += usage.resident_bytes;
      }
    }
    list.push_back(std::move(status));
  }
  return list;
}

std::optional<geo::CityFrameParams> RegionCache::Frame(const std::string& name) const {
  auto it = frames_.find(name);
  if (it == frames_.end()) return std::nullopt;
  return it->second;
}

std::optional<RegionArea> RegionCache::Area(const std::string& name) {
  hivt::MutexLock lock(&mu_);
  auto it = slots_.find(name);
  if (it == slots_.end()) return std::nullopt;
  return it->second.area;
}

std::optional<std::string> RegionCache::Find(const geo::LonLat& point) {
  hivt::MutexLock lock(&mu_);
  return locator_.Find(point);
}

void RegionCache::RebuildLocatorLocked() {
  std::vector<RegionLocator::Entry> entries;
  for (const auto& [name, slot] : slots_) {
    if (slot.area) entries.push_back({name, *slot.area});
  }
  locator_ = RegionLocator(std::move(entries));
}

}  // namespace hivt::map
