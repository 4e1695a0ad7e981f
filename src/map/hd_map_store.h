// HdMapStore: log map id -> immutable parsed HdMap. Maps are preloaded from a directory at start
// (pinned) or inserted from inline request JSON (evicted least-recently-used over a memory budget).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <list>
#include <memory>
#include <optional>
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
  // Resident maps: each parsed map (HdMap::ApproximateBytes, about 0.2-0.5 MiB for an AV2 log map)
  // and, for an inline map, the JSON it was parsed from (about 1 MiB), kept so that Insert can
  // recognise the same bytes by comparing them instead of hashing them again.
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
    // SHA-256 digests Insert computed: the inline maps its byte comparison did not recognise.
    int64_t inline_digests = 0;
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
    bool parsed = false;  // false: the store already held these bytes
  };
  // Stores an inline archive under `map_id`, or under its content id ("sha256:<hex of json>") when
  // `map_id` is empty, and returns it. Bytes equal to what the store holds (compared byte for
  // byte with the JSON it keeps, found by a fast hash for a content id) are neither hashed with
  // SHA-256 nor parsed again. A different map under an existing inline id replaces it; under a
  // pinned id it fails (FAILED_PRECONDITION). INVALID_ARGUMENT for JSON that does not parse,
  // RESOURCE_EXHAUSTED for a map (parsed and JSON) larger than the budget left by pinned maps.
  absl::StatusOr<Inserted> Insert(absl::string_view json, absl::string_view map_id = {});

  // Another format of inline map, read into an HdMap: Lanelet2 XML, built in one frame. Its content
  // ids live under `key_prefix` (one per format and frame), apart from the AV2 maps' and from
  // each other's, and share the one budget.
  struct Format {
    std::string key_prefix;  // not empty, not starting with "sha256:"
    std::function<absl::StatusOr<HdMap>(absl::string_view bytes)> parse;
  };
  // As Insert without an id, for bytes of `format`: the map stored under `format.key_prefix` and
  // the bytes' content id, which the returned map_id is (without the prefix).
  absl::StatusOr<Inserted> InsertAs(const Format& format, absl::string_view bytes);

  // The inline map stored under the content id `content_id` by an Insert without id; NOT_FOUND
  // (reason map_unavailable) when it was never sent or has been evicted. A map a caller stored
  // under an explicit id that looks like a content id is not returned.
  absl::StatusOr<std::shared_ptr<const HdMap>> GetByContentId(absl::string_view content_id,
                                                              absl::string_view key_prefix = {});

  Stats GetStats();

  // The key Insert uses for `json` when no id is given: its content id.
  static std::string ContentKey(absl::string_view json);
  // Whether `id` has the form of a content id: "sha256:" and 64 lower-case hex digits.
  static bool IsContentId(absl::string_view id);

 private:
  struct Entry {
    std::shared_ptr<const HdMap> map;
    std::string content_digest;  // SHA-256 of the JSON it was parsed from (hex)
    // Inline maps: the JSON parsed, which a later Insert compares its bytes with.
    std::shared_ptr<const std::string> json;
    // Maps stored under their content id: the fast hash of `json` that content_index_ files them
    // under.
    std::optional<size_t> json_hash;
    int64_t bytes = 0;  // the parsed map and `json`
    bool pinned = false;
    std::list<std::string>::iterator lru_position;  // inline maps only; front = most recent
  };

  explicit HdMapStore(const HdMapStoreOptions& options) : options_(options) {}

  // The stored map whose JSON equals `json`: one of those filed under `json_hash` (the maps stored
  // under their content id) when given, else the one under `map_id`. The bytes are compared
  // outside the lock.
  std::optional<Inserted> FindSameBytes(absl::string_view json, absl::string_view map_id,
                                        std::optional<size_t> json_hash,
                                        absl::string_view key_prefix);
  // Insert and InsertAs: `key_prefix` empty for AV2 JSON under `map_id` (or its content id).
  absl::StatusOr<Inserted> InsertBytes(
      absl::string_view bytes, absl::string_view map_id, absl::string_view key_prefix,
      const std::function<absl::StatusOr<HdMap>(absl::string_view)>& parse);
  void TouchLocked(Entry& entry) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EraseLocked(const std::string& map_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void EvictOverBudgetLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const HdMapStoreOptions options_;
  hivt::Mutex mu_;  // Guards the entries and counters only: no parse or IO runs under it.
  std::unordered_map<std::string, Entry> entries_ ABSL_GUARDED_BY(mu_);
  std::list<std::string> lru_ ABSL_GUARDED_BY(mu_);  // inline map ids, most recent first
  // Fast hash of the JSON -> the content ids stored with it (more than one only on a collision).
  std::unordered_multimap<size_t, std::string> content_index_ ABSL_GUARDED_BY(mu_);
  int64_t inline_digests_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t resident_bytes_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t pinned_bytes_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace hivt::map
