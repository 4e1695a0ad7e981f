// Test helpers for the preprocessing fixtures (fixtures/preprocess, fixtures/metrics): reading
// their CSV tables and building a fixture scene's inputs the way its meta.json says.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <absl/status/statusor.h>
#include <nlohmann/json.hpp>

#include "map/hd_map_loader.h"
#include "scene/preprocess.h"
#include "scene/scenario_csv.h"

namespace hivt::scene::testing {

// A CSV file with a header row; cells stay text.
struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  // Index of the named column; -1 if absent.
  int Column(const std::string& name) const;
  double Double(size_t row, const std::string& column) const;
  int64_t Int(size_t row, const std::string& column) const;
  const std::string& Text(size_t row, const std::string& column) const;
};
absl::StatusOr<CsvTable> ReadCsv(const std::filesystem::path& path);

// The scene directories (those with a meta.json: batch/ is none) of fixtures/preprocess, shared
// or bundled (support/fixture_paths.h).
std::vector<std::string> PreprocessFixtureNames();

// fixtures/preprocess/<name>, its meta.json, and the inputs it names, preprocessed as it says.
struct FixtureScene {
  std::string name;
  std::filesystem::path dir;
  nlohmann::json meta;
  ScenarioFile scenario;
  std::shared_ptr<const map::HdMap> map;  // null for map source NONE
  PreprocessOptions options;
  EncodedScene encoded;
};
absl::StatusOr<std::unique_ptr<FixtureScene>> LoadFixtureScene(const std::string& name);

}  // namespace hivt::scene::testing
