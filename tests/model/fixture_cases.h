// The reference fixture cases of fixtures/hivt, shared or bundled (support/fixture_paths.h), for
// the model tests.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "support/fixture_paths.h"

namespace hivt::model::testing {

inline std::filesystem::path FixtureRoot() { return ::hivt::testing::FixturePath("fixtures/hivt"); }

inline std::filesystem::path FixtureCase(const std::string& name) {
  return ::hivt::testing::FixturePath("fixtures/hivt/" + name);
}

// Every case directory (one holding config.json) of the fixture root, sorted by name.
inline std::vector<std::string> FixtureCaseNames() {
  return ::hivt::testing::FixtureDirectories("fixtures/hivt", "config.json");
}

}  // namespace hivt::model::testing
