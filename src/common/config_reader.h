// ConfigNode: typed, path-aware reads from a YAML config file. Unknown keys are errors, and
// every error names the key path ("batching.max_batch_delay_ms: expected an integer").
#pragma once

#include <filesystem>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

namespace hivt {

// A mapping node of a parsed YAML document. Thread-compatible; cheap to copy.
class ConfigNode {
 public:
  static absl::StatusOr<ConfigNode> ParseFile(const std::filesystem::path& path);
  static absl::StatusOr<ConfigNode> ParseString(absl::string_view yaml, absl::string_view name);

  ConfigNode(const ConfigNode&);
  ConfigNode& operator=(const ConfigNode&);
  ~ConfigNode();

  // Fails on any key of this mapping that is not in `allowed`.
  absl::Status CheckKeys(std::initializer_list<absl::string_view> allowed) const;

  // The keys of this mapping, in file order (for mappings keyed by name, such as regions).
  std::vector<std::string> Keys() const;

  // Each Read leaves *out unchanged when the key is absent (the field's default stays).
  absl::Status Read(absl::string_view key, int* out) const;
  absl::Status Read(absl::string_view key, double* out) const;
  absl::Status Read(absl::string_view key, bool* out) const;
  absl::Status Read(absl::string_view key, std::string* out) const;
  // A path value, resolved against the config file's directory when relative.
  absl::Status ReadPath(absl::string_view key, std::string* out) const;

  // Whether `key` holds a mapping (not a scalar, not absent).
  bool HasMapping(absl::string_view key) const;
  // The mapping under `key`, or nullopt when absent; an error when present but not a mapping.
  absl::StatusOr<std::optional<ConfigNode>> Child(absl::string_view key) const;

  const std::string& path() const { return path_; }

 private:
  struct Impl;
  ConfigNode(std::shared_ptr<const Impl> impl, std::string path);
  std::string KeyPath(absl::string_view key) const;

  std::shared_ptr<const Impl> impl_;
  std::string path_;  // key path of this node, empty at the root
};

}  // namespace hivt
