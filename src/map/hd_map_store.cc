#include "map/hd_map_store.h"

#include <algorithm>
#include <fstream>
#include <iterator>
#include <system_error>
#include <utility>
#include <vector>

#include <absl/hash/hash.h>
#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/strip.h>

#include "common/error_reason.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "map/log_map_archive.h"

namespace hivt::map {
namespace {

constexpr absl::string_view kCitySeparator = "____";
constexpr absl::string_view kContentIdPrefix = "sha256:";
constexpr size_t kSha256HexDigits = 64;

// Content keys use a cryptographic digest (Sha256Hex), because they come from callers: one who
// could make two maps collide could otherwise have another caller's scenes run on a map of their
// choosing. For the same reason the fast hash that finds held bytes (absl::Hash, tens of GB/s
// against SHA-256's ~1) only proposes a stored map: the bytes themselves are compared.
std::string KeyOfDigest(absl::string_view hex_digest) {
  return absl::StrCat(kContentIdPrefix, hex_digest);
}

size_t FastHash(absl::string_view json) { return absl::Hash<absl::string_view>{}(json); }

// "log_map_archive_<log id>.json" (motion forecasting) or
// "log_map_archive_<log id>____<city>_city_<n>.json" (sensor logs) -> <log id>.
std::string LogIdOfArchive(absl::string_view file_name) {
  absl::string_view id =
      file_name.substr(kLogMapArchivePrefix.size(), file_name.size() - kLogMapArchivePrefix.size() -
                                                        kLogMapArchiveSuffix.size());
  return std::string(id.substr(0, id.find(kCitySeparator)));
}

}  // namespace

absl::Status HdMapStoreOptions::Validate() const {
  if (memory_budget_bytes <= 0) {
    return InvalidArgument(ErrorReason::kInvalidMap, "hd_map_store.memory_budget_bytes",
                           "must be positive");
  }
  return map.Validate();
}

absl::StatusOr<std::unique_ptr<HdMapStore>> HdMapStore::Create(const HdMapStoreOptions& options) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  return std::unique_ptr<HdMapStore>(new HdMapStore(options));
}

std::string HdMapStore::ContentKey(absl::string_view json) { return KeyOfDigest(Sha256Hex(json)); }

bool HdMapStore::IsContentId(absl::string_view id) {
  if (!absl::ConsumePrefix(&id, kContentIdPrefix) || id.size() != kSha256HexDigits) return false;
  return std::all_of(id.begin(), id.end(),
                     [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

absl::Status HdMapStore::PreloadDirectory(const std::filesystem::path& dir) {
  std::error_code error;
  std::filesystem::directory_iterator it(dir, error);
  if (error) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat(dir.string(), ": ", error.message()));
  }
  std::vector<std::filesystem::path> files;
  for (; it != std::filesystem::directory_iterator(); it.increment(error)) {
    if (error) break;
    const std::string name = it->path().filename().string();
    if (IsLogMapArchiveName(name) && it->is_regular_file()) {
      files.push_back(it->path());
    }
  }
  if (error) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat(dir.string(), ": ", error.message()));
  }
  std::sort(files.begin(), files.end());

  // Parse everything first, so that a bad file leaves the store as it was.
  struct Loaded {
    std::string map_id;
    Entry entry;
  };
  std::vector<Loaded> loaded;
  int64_t new_pinned_bytes = 0;
  for (const std::filesystem::path& file : files) {
    const std::string name = file.filename().string();
    std::string map_id = LogIdOfArchive(name);
    for (const Loaded& other : loaded) {
      if (other.map_id == map_id) {
        return MakeError(absl::StatusCode::kAlreadyExists, ErrorReason::kInvalidMap,
                         absl::StrCat(file.string(), ": map id ", map_id, " appears twice"));
      }
    }
    HIVT_ASSIGN_OR_RETURN(HdMap map, LoadHdMapFile(file, options_.map));
    // Read again for the digest (startup only): the loader names the file in its errors.
    std::ifstream in(file, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    Entry entry;
    entry.bytes = static_cast<int64_t>(map.ApproximateBytes());
    entry.map = std::make_shared<const HdMap>(std::move(map));
    entry.content_digest = Sha256Hex(bytes);
    entry.pinned = true;
    new_pinned_bytes += entry.bytes;
    loaded.push_back(Loaded{std::move(map_id), std::move(entry)});
  }

  hivt::MutexLock lock(&mu_);
  int64_t replaced_pinned_bytes = 0;
  for (const Loaded& item : loaded) {
    const auto existing = entries_.find(item.map_id);
    if (existing != entries_.end() && existing->second.pinned) {
      replaced_pinned_bytes += existing->second.bytes;
    }
  }
  const int64_t pinned_after = pinned_bytes_ - replaced_pinned_bytes + new_pinned_bytes;
  if (pinned_after > options_.memory_budget_bytes) {
    return MakeError(absl::StatusCode::kResourceExhausted, ErrorReason::kInvalidMap,
                     absl::StrCat(dir.string(), ": preloaded maps take ", pinned_after,
                                  " bytes, over the budget of ", options_.memory_budget_bytes));
  }
  for (Loaded& item : loaded) {
    if (entries_.count(item.map_id) != 0) EraseLocked(item.map_id);
    resident_bytes_ += item.entry.bytes;
    pinned_bytes_ += item.entry.bytes;
    entries_.emplace(std::move(item.map_id), std::move(item.entry));
  }
  EvictOverBudgetLocked();
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const HdMap>> HdMapStore::Get(absl::string_view map_id) {
  hivt::MutexLock lock(&mu_);
  const auto it = entries_.find(std::string(map_id));
  if (it == entries_.end()) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat("hd_map_id: no map \"", map_id, "\""));
  }
  TouchLocked(it->second);
  return it->second.map;
}

absl::StatusOr<std::shared_ptr<const HdMap>> HdMapStore::GetByContentId(
    absl::string_view content_id, absl::string_view key_prefix) {
  hivt::MutexLock lock(&mu_);
  const auto it = entries_.find(absl::StrCat(key_prefix, content_id));
  if (it == entries_.end() || !it->second.json_hash.has_value()) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat(content_id, " not held"));
  }
  TouchLocked(it->second);
  return it->second.map;
}

std::optional<HdMapStore::Inserted> HdMapStore::FindSameBytes(absl::string_view json,
                                                              absl::string_view map_id,
                                                              std::optional<size_t> json_hash,
                                                              absl::string_view key_prefix) {
  const std::string content_keys = absl::StrCat(key_prefix, kContentIdPrefix);
  struct Candidate {
    std::string map_id;
    std::shared_ptr<const HdMap> map;
    std::shared_ptr<const std::string> json;
  };
  std::vector<Candidate> candidates;
  {
    hivt::MutexLock lock(&mu_);
    auto consider = [&](const std::string& id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
      const auto it = entries_.find(id);
      if (it != entries_.end() && it->second.json != nullptr) {
        candidates.push_back(Candidate{id, it->second.map, it->second.json});
      }
    };
    if (json_hash.has_value()) {
      const auto [begin, end] = content_index_.equal_range(*json_hash);
      for (auto it = begin; it != end; ++it) {
        // Equal bytes of another format, or built in another frame, are another map.
        if (absl::StartsWith(it->second, content_keys)) consider(it->second);
      }
    } else {
      consider(std::string(map_id));
    }
  }
  for (Candidate& candidate : candidates) {
    if (*candidate.json != json) continue;
    hivt::MutexLock lock(&mu_);
    // Unless evicted or replaced meanwhile; the caller gets the map either way.
    const auto it = entries_.find(candidate.map_id);
    if (it != entries_.end() && it->second.map == candidate.map) TouchLocked(it->second);
    return Inserted{candidate.map_id.substr(key_prefix.size()), std::move(candidate.map),
                    /*parsed=*/false};
  }
  return std::nullopt;
}

absl::StatusOr<HdMapStore::Inserted> HdMapStore::Insert(absl::string_view json,
                                                        absl::string_view map_id) {
  return InsertBytes(json, map_id, /*key_prefix=*/{}, [this](absl::string_view bytes) {
    return ParseHdMapJson(bytes, options_.map);
  });
}

absl::StatusOr<HdMapStore::Inserted> HdMapStore::InsertAs(const Format& format,
                                                          absl::string_view bytes) {
  if (format.key_prefix.empty() || absl::StartsWith(format.key_prefix, kContentIdPrefix)) {
    return absl::InternalError("HdMapStore::InsertAs: a format needs its own key prefix");
  }
  return InsertBytes(bytes, /*map_id=*/{}, format.key_prefix, format.parse);
}

absl::StatusOr<HdMapStore::Inserted> HdMapStore::InsertBytes(
    absl::string_view json, absl::string_view map_id, absl::string_view key_prefix,
    const std::function<absl::StatusOr<HdMap>(absl::string_view)>& parse) {
  // Hashed outside the lock; only maps stored under their content id are filed by it.
  const std::optional<size_t> json_hash =
      map_id.empty() ? std::optional<size_t>(FastHash(json)) : std::nullopt;
  if (std::optional<Inserted> held = FindSameBytes(json, map_id, json_hash, key_prefix)) {
    return *std::move(held);
  }

  std::string digest = Sha256Hex(json);
  std::string key =
      map_id.empty() ? absl::StrCat(key_prefix, KeyOfDigest(digest)) : std::string(map_id);
  // What the caller knows the map by.
  auto public_id = [&key, key_prefix] { return key.substr(key_prefix.size()); };
  auto pinned_conflict = [&key] {
    return MakeError(absl::StatusCode::kFailedPrecondition, ErrorReason::kInvalidMap,
                     absl::StrCat("hd_map.log_map_id: \"", key,
                                  "\" is a preloaded map; an inline map may not replace it"));
  };
  {
    hivt::MutexLock lock(&mu_);
    ++inline_digests_;
    const auto it = entries_.find(key);
    if (it != entries_.end()) {
      // A preloaded file's bytes, or bytes another request stored since FindSameBytes looked.
      if (it->second.content_digest == digest) {
        TouchLocked(it->second);
        return Inserted{public_id(), it->second.map, /*parsed=*/false};
      }
      if (it->second.pinned) return pinned_conflict();
    }
  }

  HIVT_ASSIGN_OR_RETURN(HdMap parsed, parse(json));
  Entry entry;
  entry.bytes = static_cast<int64_t>(parsed.ApproximateBytes() + json.size());
  entry.map = std::make_shared<const HdMap>(std::move(parsed));
  entry.content_digest = std::move(digest);
  entry.json = std::make_shared<const std::string>(json);
  entry.json_hash = json_hash;

  hivt::MutexLock lock(&mu_);
  if (entry.bytes > options_.memory_budget_bytes - pinned_bytes_) {
    return MakeError(
        absl::StatusCode::kResourceExhausted, ErrorReason::kInvalidMap,
        absl::StrCat("the map takes ", entry.bytes,
                     " bytes parsed and as sent; the map budget has ",
                     options_.memory_budget_bytes - pinned_bytes_, " bytes for inline maps"));
  }
  // Another request may have stored this id while we parsed.
  if (const auto it = entries_.find(key); it != entries_.end()) {
    if (it->second.content_digest == entry.content_digest) {
      TouchLocked(it->second);
      return Inserted{public_id(), it->second.map, /*parsed=*/true};
    }
    if (it->second.pinned) return pinned_conflict();
    EraseLocked(key);
  }
  if (entry.json_hash.has_value()) content_index_.emplace(*entry.json_hash, key);
  lru_.push_front(key);
  entry.lru_position = lru_.begin();
  resident_bytes_ += entry.bytes;
  std::shared_ptr<const HdMap> map = entry.map;
  entries_.emplace(key, std::move(entry));
  EvictOverBudgetLocked();
  return Inserted{public_id(), std::move(map), /*parsed=*/true};
}

HdMapStore::Stats HdMapStore::GetStats() {
  hivt::MutexLock lock(&mu_);
  Stats stats;
  stats.num_maps = entries_.size();
  stats.num_pinned = entries_.size() - lru_.size();
  stats.resident_bytes = resident_bytes_;
  stats.inline_digests = inline_digests_;
  return stats;
}

void HdMapStore::TouchLocked(Entry& entry) {
  if (entry.pinned) return;
  lru_.splice(lru_.begin(), lru_, entry.lru_position);
}

void HdMapStore::EraseLocked(const std::string& map_id) {
  const auto it = entries_.find(map_id);
  if (it == entries_.end()) return;
  resident_bytes_ -= it->second.bytes;
  if (it->second.json_hash.has_value()) {
    const auto [begin, end] = content_index_.equal_range(*it->second.json_hash);
    for (auto indexed = begin; indexed != end; ++indexed) {
      if (indexed->second == map_id) {
        content_index_.erase(indexed);
        break;
      }
    }
  }
  if (it->second.pinned) {
    pinned_bytes_ -= it->second.bytes;
  } else {
    lru_.erase(it->second.lru_position);
  }
  entries_.erase(it);
}

void HdMapStore::EvictOverBudgetLocked() {
  while (resident_bytes_ > options_.memory_budget_bytes && !lru_.empty()) {
    const std::string oldest = lru_.back();
    EraseLocked(oldest);
  }
}

}  // namespace hivt::map
