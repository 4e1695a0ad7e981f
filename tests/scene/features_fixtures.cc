#include "scene/features_fixtures.h"

#include <fstream>
#include <utility>

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_split.h>
#include <gtest/gtest.h>

#include "common/paths.h"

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
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  CsvTable table;
  std::string line;
  if (!std::getline(in, line)) return absl::InvalidArgumentError(path.string() + ": empty");
  table.header = absl::StrSplit(line, ',');
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    table.rows.push_back(absl::StrSplit(line, ','));
    if (table.rows.back().size() != table.header.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path.string(), ": row ", table.rows.size(), " has the wrong cell count"));
    }
  }
  return table;
}

std::vector<std::string> PreprocessFixtureNames() {
  return {
      "0a1e6f0a-1817-4a98-b02e-db8c9327d151",       "0a1e6f0a-1817-4a98-b02e-db8c9327d151_r125",
      "0a1e6f0a-1817-4a98-b02e-db8c9327d151_nomap", "edge_cases",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000",  "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s010",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s020",  "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s030",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s040",  "3bffdcff-c3a7-38b6-a0f2-64196d130958_s000",
      "3bffdcff-c3a7-38b6-a0f2-64196d130958_s010",  "3bffdcff-c3a7-38b6-a0f2-64196d130958_s020",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000",  "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s010",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s020",  "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s030",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s040",
  };
}

absl::StatusOr<std::unique_ptr<FixtureScene>> LoadFixtureScene(const std::string& name) {
  auto fixture = std::make_unique<FixtureScene>();
  fixture->name = name;
  fixture->dir = SharedPath("fixtures/preprocess/" + name);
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
      ReadScenarioCsv(SharedDir() / source["scenario"].get<std::string>());
  if (!scenario.ok()) return scenario.status();
  fixture->scenario = *std::move(scenario);
  if (source["map_source"] == "hd") {
    absl::StatusOr<map::HdMap> map =
        map::LoadHdMapFile(SharedDir() / source["map"].get<std::string>());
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
