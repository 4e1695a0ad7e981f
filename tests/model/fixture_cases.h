// The reference fixture cases under shared/fixtures/hivt, for the model tests.
#pragma once

#include <algorithm>
#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "common/paths.h"

namespace hivt::model::testing {

inline std::filesystem::path FixtureRoot() { return SharedPath("fixtures/hivt"); }

inline std::filesystem::path FixtureCase(const std::string& name) { return FixtureRoot() / name; }

// Every case directory (one holding config.json), sorted by name; empty without the fixtures.
inline std::vector<std::string> FixtureCaseNames() {
  std::vector<std::string> names;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(FixtureRoot(), error)) {
    if (entry.is_directory() && std::filesystem::exists(entry.path() / "config.json")) {
      names.push_back(entry.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace hivt::model::testing
