#include "scene/features_fixtures.h"

#include <fstream>
#include <utility>

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>

#include "common/csv.h"
#include "support/fixture_paths.h"

namespace hivt::scene::testing {

int CsvTable::Column(const std::string& name) const {
  for (size_t c = 0; c < header.size(); ++c) {
    if (header[c] == name) return static_cast<int>(c);
  }
  return -1;
}

const std::string& CsvTable::Text(size_t row, const std::string& column) const {
  return rows.at(row).at(Column(column));
}

double CsvTable::Double(size_t row, const std::string& column) const {
  double value = 0.0;
  if (!absl::SimpleAtod(Text(row, column), &value)) {
    ADD_FAILURE_AT(__FILE__, __LINE__) << "not a number in column " << column;
  }
  return value;
}

int64_t CsvTable::Int(size_t row, const std::string& column) const {
  int64_t value = 0;
  if (!absl::SimpleAtoi(Text(row, column), &value)) {
    ADD_FAILURE_AT(__FILE__, __LINE__) << "not an integer in column " << column;
  }
  return value;
}

absl::StatusOr<CsvTable> ReadCsv(const std::filesystem::path& path) {
  absl::StatusOr<hivt::CsvTable> read = hivt::CsvTable::Read(path);
  if (!read.ok()) return read.status();
  CsvTable table;
  table.header = read->header();
  for (size_t r = 0; r < read->num_rows(); ++r) table.rows.push_back(read->Row(r));
  return table;
}

std::vector<std::string> PreprocessFixtureNames() {
  return ::hivt::testing::FixtureDirectories("fixtures/preprocess", "meta.json");
}

absl::StatusOr<std::unique_ptr<FixtureScene>> LoadFixtureScene(const std::string& name) {
  auto fixture = std::make_unique<FixtureScene>();
  fixture->name = name;
  fixture->dir = ::hivt::testing::FixturePath("fixtures/preprocess/" + name);
  const std::filesystem::path meta_path = fixture->dir / "meta.json";
  std::ifstream meta(meta_path);
  if (!meta) return absl::NotFoundError(absl::StrCat(meta_path.string(), ": cannot open"));
  try {
    fixture->meta = nlohmann::json::parse(meta);
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(meta_path.string(), ": ", e.what()));
  }
  const nlohmann::json& source = fixture->meta["source"];
  absl::StatusOr<ScenarioFile> scenario =
      ReadScenarioCsv(::hivt::testing::FixturePath(source["scenario"].get<std::string>()));
  if (!scenario.ok()) return scenario.status();
  fixture->scenario = *std::move(scenario);
  if (source["map_source"] == "hd") {
    absl::StatusOr<map::HdMap> map =
        map::LoadHdMapFile(::hivt::testing::FixturePath(source["map"].get<std::string>()));
    if (!map.ok()) return map.status();
    fixture->map = std::make_shared<const map::HdMap>(*std::move(map));
  }
  fixture->options.map_radius_m = fixture->meta["config"]["map_radius"].get<double>();
  const GroundTruth truth{fixture->scenario.futures, fixture->scenario.object_categories};
  absl::StatusOr<EncodedScene> encoded =
      PreprocessScene(fixture->scenario.scene, fixture->map ? &fixture->map->index : nullptr,
                      fixture->options, truth);
  if (!encoded.ok()) return encoded.status();
  fixture->encoded = *std::move(encoded);
  return fixture;
}

}  // namespace hivt::scene::testing
