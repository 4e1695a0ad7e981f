// Shared helpers of the hivt-inspect tests: the fixture scene lists, temp directories, files.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace hivt::inspect::testing {

// The scene directories (those with a meta.json: batch/ is none) of fixtures/preprocess and of
// fixtures/osm, shared or bundled (support/fixture_paths.h).
std::vector<std::string> PreprocessFixtureScenes();
std::vector<std::string> OsmFixtureScenes();

// A fresh, empty directory below the gtest temp dir, named after the running test; each call
// within one test gives another one.
std::filesystem::path FreshTempDir();

nlohmann::json ReadJsonFile(const std::filesystem::path& file);
std::string ReadFile(const std::filesystem::path& file);
void WriteFile(const std::filesystem::path& file, const std::string& bytes);

}  // namespace hivt::inspect::testing
