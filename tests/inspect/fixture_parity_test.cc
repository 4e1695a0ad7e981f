// hivt-inspect against the shared reference outputs: preprocess + compare on every scene of
// fixtures/preprocess, osm-lanes + compare on every scene and source of fixtures/osm. These run the
// tool's own functions (main.cc only parses flags); cli_test.cc runs the binary itself.
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <utility>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "inspect/compare.h"
#include "inspect/inspect_test_support.h"
#include "inspect/reference_writer.h"
#include "inspect/scene_source.h"
#include "map/osm_region.h"
#include "map/region_cache.h"
#include "scene/scene_input.h"
#include "support/fixture_paths.h"

namespace hivt::inspect {
namespace {

using ::hivt::testing::FixturePath;
using testing::FreshTempDir;
using testing::ReadJsonFile;

std::string TestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name) {
    if (c == '-') c = '_';
  }
  return name;
}

// The inputs a fixtures/preprocess meta.json names, as hivt-inspect preprocess flags.
SceneSourceOptions OptionsFromMeta(const nlohmann::json& meta) {
  const nlohmann::json& source = meta.at("source");
  SceneSourceOptions options;
  options.scenario_file = FixturePath(source.at("scenario").get<std::string>());
  options.scene_dir = options.scenario_file.parent_path();
  const std::string map_source = source.at("map_source").get<std::string>();
  options.map_source = *scene::MapSourceFromName(map_source);
  if (map_source == "hd") options.hd_map_file = FixturePath(source.at("map").get<std::string>());
  options.map_radius_m = meta.at("config").at("map_radius").get<double>();
  return options;
}

class PreprocessFixtureCompareTest : public ::testing::TestWithParam<std::string> {};

TEST_P(PreprocessFixtureCompareTest, WritesTheReferenceFormatAndComparesClean) {
  const std::filesystem::path fixture = FixturePath("fixtures/preprocess/" + GetParam());
  if (!std::filesystem::exists(fixture / "meta.json")) {
    GTEST_SKIP() << "shared fixture missing (set HIVT_SHARED_DIR): " << fixture;
  }
  const nlohmann::json meta = ReadJsonFile(fixture / "meta.json");
  absl::StatusOr<std::unique_ptr<LoadedScene>> scene = LoadScene(OptionsFromMeta(meta));
  ASSERT_TRUE(scene.ok()) << GetParam() << ": " << scene.status();
  const std::filesystem::path out = FreshTempDir();
  PreprocessWriteOptions options;
  options.local_radius_m = meta.at("config").at("local_radius").get<double>();
  absl::StatusOr<WriteSummary> written = WritePreprocessReference(**scene, out, options);
  ASSERT_TRUE(written.ok()) << GetParam() << ": " << written.status();
  EXPECT_EQ(written->files.size(), 6u);

  absl::StatusOr<CompareReport> report = CompareDirectories(fixture, out);
  ASSERT_TRUE(report.ok()) << GetParam() << ": " << report.status();
  EXPECT_EQ(report->kind, "preprocess");
  EXPECT_TRUE(report->ok()) << GetParam() << ":\n" << FormatReport(*report);
  // Every file of the format took part.
  std::map<std::string, int> columns_per_file;
  for (const ColumnResult& column : report->columns) ++columns_per_file[column.file];
  for (const char* file :
       {"agents.csv", "agent_steps.csv", "future.csv", "lanes.csv", "aa_steps.csv", "meta.json"}) {
    EXPECT_GT(columns_per_file[file], 0) << GetParam() << ": " << file << " not compared";
  }
}

INSTANTIATE_TEST_SUITE_P(EveryFixtureScene, PreprocessFixtureCompareTest,
                         ::testing::ValuesIn(testing::PreprocessFixtureScenes()), TestName);

// The scenes of the shared fixtures' README: all of them when the fixture root is the shared one
// (always under CI), else the bundled part.
TEST(PreprocessFixtureListTest, TheFixtureRootHoldsEveryReferenceSceneOrTheBundledPart) {
  const std::vector<std::string> reference_scenes = {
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
  EXPECT_TRUE(
      ::hivt::testing::HoldsTheFixtureSet("fixtures/preprocess", "meta.json", reference_scenes));
}

// One OSM file read once per test binary and city (the Austin XML is 2.6 MB).
const map::OsmLanes& CachedOsm(const std::filesystem::path& file, scene::City city) {
  static std::map<std::pair<std::string, int>, std::unique_ptr<map::OsmLanes>> cache;
  std::unique_ptr<map::OsmLanes>& entry = cache[{file.string(), static_cast<int>(city)}];
  if (entry == nullptr) {
    absl::StatusOr<map::OsmLanes> lanes = map::LoadOsmLanesInCity(
        file, scene::CityCode(city), map::RegionCacheOptions().region.lanes);
    EXPECT_TRUE(lanes.ok()) << lanes.status();
    entry = std::make_unique<map::OsmLanes>(lanes.ok() ? *std::move(lanes) : map::OsmLanes{});
  }
  return *entry;
}

class OsmFixtureCompareTest : public ::testing::TestWithParam<std::string> {};

TEST_P(OsmFixtureCompareTest, WritesEverySourceAtBothReceptiveFieldsAndComparesClean) {
  const std::filesystem::path fixture = FixturePath("fixtures/osm/" + GetParam());
  if (!std::filesystem::exists(fixture / "meta.json")) {
    GTEST_SKIP() << "shared fixture missing (set HIVT_SHARED_DIR): " << fixture;
  }
  const nlohmann::json meta = ReadJsonFile(fixture / "meta.json");
  absl::StatusOr<scene::ScenarioFile> scenario =
      scene::ReadScenarioCsv(FixturePath(meta.at("scenario").get<std::string>()));
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  const std::vector<map::Point2> agents = AgentsNow(*scenario);
  EXPECT_EQ(static_cast<int64_t>(agents.size()), meta.at("agents_at_current_step").get<int64_t>());
  ASSERT_FALSE(meta.at("sources").empty());

  for (const auto& [name, source] : meta.at("sources").items()) {
    std::vector<std::string> files = {source.at("osm").get<std::string>()};
    if (source.contains("same_output_for")) {
      for (const auto& other : source.at("same_output_for")) files.push_back(other);
    }
    for (const std::string& osm : files) {
      for (double radius : {125.0, 100.0}) {
        SCOPED_TRACE(absl::StrCat(name, " from ", osm, " at ", radius, " m"));
        const std::filesystem::path osm_file = FixturePath(osm);
        const map::OsmLanes& lanes = CachedOsm(osm_file, *scenario->scene.city);
        const std::filesystem::path out = FreshTempDir() / std::to_string(static_cast<int>(radius));
        OsmWriteOptions options;
        options.name = name;
        options.radius_m = radius;
        absl::StatusOr<WriteSummary> written =
            WriteOsmReference(lanes, agents, osm_file, out, options);
        ASSERT_TRUE(written.ok()) << written.status();
        CompareOptions compare;
        compare.osm_radius_m = radius;
        absl::StatusOr<CompareReport> report = CompareDirectories(fixture, out, compare);
        ASSERT_TRUE(report.ok()) << report.status();
        EXPECT_EQ(report->kind, "osm");
        EXPECT_TRUE(report->ok()) << GetParam() << ":\n" << FormatReport(*report);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(EveryFixtureScene, OsmFixtureCompareTest,
                         ::testing::ValuesIn(testing::OsmFixtureScenes()), TestName);

TEST(OsmFixtureListTest, TheFixtureRootHoldsEveryReferenceSceneOrTheBundledPart) {
  EXPECT_TRUE(::hivt::testing::HoldsTheFixtureSet("fixtures/osm", "meta.json",
                                                  ::hivt::testing::OsmFixtureSceneNames()));
}

}  // namespace
}  // namespace hivt::inspect
