// Shared helpers of the hivt-inspect tests: the fixture scene lists, temp directories, files.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace hivt::inspect::testing {

// Every scene directory of fixtures/preprocess (batch/ holds no scene of its own).
const std::vector<std::string>& PreprocessFixtureScenes();
// Every scene directory of fixtures/osm.
const std::vector<std::string>& OsmFixtureScenes();

// A fresh, empty directory below the gtest temp dir, named after the running test; each call
// within one test gives another one.
std::filesystem::path FreshTempDir();

nlohmann::json ReadJsonFile(const std::filesystem::path& file);
std::string ReadFile(const std::filesystem::path& file);
void WriteFile(const std::filesystem::path& file, const std::string& bytes);

// Directory names below `dir` that hold `marker` (e.g. "meta.json"), sorted.
std::vector<std::string> SubdirectoriesWith(const std::filesystem::path& dir,
                                            const std::string& marker);

}  // namespace hivt::inspect::testing
