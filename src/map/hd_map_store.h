// HdMapStore: log map id -> immutable parsed HdMap. Maps are preloaded from a directory at start
// (pinned) or inserted from inline request JSON (evicted least-recently-used over a memory budget).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <list>
#include <memory>
#include <string>
#include <unordered_map>

#include <absl/base/thread_annotations.h>
#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

#include "common/mutex.h"
#include "map/hd_map_loader.h"

namespace hivt::map {

struct HdMapStoreOptions {
  // Resident parsed maps (HdMap::ApproximateBytes); a parsed AV2 log map takes about 0.2-0.5 MiB.
  int64_t memory_budget_bytes = int64_t{256} << 20;
  HdMapOptions map;  // centerline points and index cell size; must match the served model
  absl::Status Validate() const;
};

// Thread-safe. Get and Insert return shared pointers, so a request keeps the map it got even when
// the store evicts or replaces that entry meanwhile. Parsing runs outside the lock.
class HdMapStore {
 public:
  struct Stats {
    size_t num_maps = 0;
    size_t num_pinned = 0;
    int64_t resident_bytes = 0;
  };

  static absl::StatusOr<std::unique_ptr<HdMapStore>> Create(const HdMapStoreOptions& options);

  // Parses every `log_map_archive_*.json` directly in `dir` and pins it under its log id: the file
  // name between `log_map_archive_` and `.json`, cut before a `____<city>_city_<n>` suffix (AV2
  // archives carry no id inside). Fails on an unreadable directory or map, two files of one log id,
  // or pinned maps over the budget; then nothing is stored.
  absl::Status PreloadDirectory(const std::filesystem::path& dir);

  // The map stored under `map_id`; NOT_FOUND (reason map_unavailable) if there is none.
  absl::StatusOr<std::shared_ptr<const HdMap>> Get(absl::string_view map_id);

  struct Inserted {
    std::string map_id;
    std::shared_ptr<const HdMap> map;
  };
  // Stores an inline archive under `map_id`, or under "sha256:<hex of json>" when `map_id` is
  // empty, and returns it. Bytes equal to what the id already holds are not parsed again. A
  // different map under an existing inline id replaces it; under a pinned id it fails
  // (FAILED_PRECONDITION). INVALID_ARGUMENT for JSON that does not parse, RESOURCE_EXHAUSTED for a
  // map larger than the budget left by pinned maps.
  absl::StatusOr<Inserted> Insert(absl::string_view json, absl::string_view map_id = {});

  Stats GetStats();

  // The key Insert uses for `json` when no id is given.
  static std::string ContentKey(absl::string_view json);

 private:
  struct Entry {
    std::shared_ptr<const HdMap> map;
    std::string content_digest;  // SHA-256 of the JSON it was parsed from (hex)
    int64_t bytes = 0;
    bool pinned = false;
    std::list<std::string>::iterator lru_position;  // inline maps only; front = most recent
  };

  explicit HdMapStore(const HdMapStoreOptions& options) : options_(options) {}

  void TouchLocked(Entry& entry) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EraseLocked(const std::string& map_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EvictOverBudgetLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const HdMapStoreOptions options_;
  hivt::Mutex mu_;  // Guards the entries and counters only: no parse or IO runs under it.
  std::unordered_map<std::string, Entry> entries_ ABSL_GUARDED_BY(mu_);
  std::list<std::string> lru_ ABSL_GUARDED_BY(mu_);  // inline map ids, most recent first
  int64_t resident_bytes_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t pinned_bytes_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace hivt::map
