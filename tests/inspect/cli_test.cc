// The hivt-inspect binary end to end: exit codes (0 ok, 1 failure or mismatch, 2 usage), results on
// stdout, one-line errors on stderr naming the file, row and column; the lanelet2 subcommand on the
// shared Lanelet2 maps and on a bundled scene's HD map converted to Lanelet2.
#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <absl/strings/str_replace.h>
#include <absl/strings/str_split.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include "common/csv.h"
#include "common/error_reason.h"
#include "geo/city_frame.h"
#include "inspect/inspect_test_support.h"
#include "map/hd_map_loader.h"
#include "map/lanelet2_from_av2.h"
#include "map/lanelet2_map.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "support/fixture_paths.h"

namespace hivt::inspect {
namespace {

using ::hivt::testing::FixturePath;
using testing::FreshTempDir;
using ::testing::HasSubstr;
using testing::ReadFile;
using ::testing::StartsWith;
using testing::WriteFile;

constexpr const char* kAv2Scene = "data/av2/0a1e6f0a-1817-4a98-b02e-db8c9327d151";
constexpr const char* kPitScene = "data/av2_sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000";
constexpr const char* kKarlsruheMap = "data/lanelet2/karlsruhe_mapping_example.osm";
constexpr const char* kAutowareMap = "data/lanelet2/autoware_test_map.osm";

struct Result {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs hivt-inspect with `args` (shell words), capturing stdout and stderr.
Result RunInspect(const std::string& args) {
  const std::filesystem::path dir = FreshTempDir();
  const std::string command =
      absl::StrCat("'", HIVT_INSPECT_BINARY, "' ", args, " >'", (dir / "out").string(), "' 2>'",
                   (dir / "err").string(), "'");
  const int status = std::system(command.c_str());
  Result result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = ReadFile(dir / "out");
  result.err = ReadFile(dir / "err");
  return result;
}

std::string Q(const std::filesystem::path& path) { return "'" + path.string() + "'"; }

int Lines(const std::string& text) {
  int lines = 0;
  for (char c : text) lines += c == '\n' ? 1 : 0;
  return lines;
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* dir : {kAv2Scene, kPitScene}) {
      if (!std::filesystem::exists(FixturePath(dir))) {
        GTEST_SKIP() << "shared data missing (set HIVT_SHARED_DIR): " << FixturePath(dir);
      }
    }
  }
};

TEST_F(CliTest, PrintsHelpAndVersionAndRejectsUsageErrorsWithExitTwo) {
  EXPECT_EQ(RunInspect("--help").exit_code, 0);
  const Result version = RunInspect("--version");
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_THAT(version.out, StartsWith("hivt-inspect "));
  EXPECT_EQ(RunInspect("").exit_code, 2) << "a subcommand is required";
  EXPECT_EQ(RunInspect("preprocess --scene x").exit_code, 2) << "--out is required";
  EXPECT_EQ(RunInspect("preprocess --scene x --out y --map-source osm").exit_code, 2)
      << "--osm is required with --map-source osm";
  EXPECT_EQ(RunInspect("svg --scene x --out y.svg --map-source lidar").exit_code, 2);
  EXPECT_EQ(RunInspect("preprocess --scene x --out y --map-source lanelet2").exit_code, 2)
      << "--lanelet2 is required with --map-source lanelet2";
  EXPECT_EQ(RunInspect("lanelet2 --out y").exit_code, 2) << "--map is required";
}

TEST_F(CliTest, PreprocessesASceneDirectoryThatComparesCleanWithItsFixture) {
  const std::filesystem::path fixture =
      FixturePath("fixtures/preprocess/0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  const std::filesystem::path out = FreshTempDir();
  const Result preprocess =
      RunInspect(absl::StrCat("preprocess --scene ", Q(FixturePath(kAv2Scene)), " --out ", Q(out)));
  ASSERT_EQ(preprocess.exit_code, 0) << preprocess.err;
  EXPECT_THAT(preprocess.out, HasSubstr("25 nodes"));
  EXPECT_EQ(preprocess.err, "");
  const Result compare =
      RunInspect(absl::StrCat("compare --expected ", Q(fixture), " --actual ", Q(out)));
  EXPECT_EQ(compare.exit_code, 0) << compare.out << compare.err;
  EXPECT_THAT(compare.out, HasSubstr("PASS"));
  EXPECT_THAT(compare.out, HasSubstr("lane_edge_sum_x"));
  const Result json =
      RunInspect(absl::StrCat("compare --json --expected ", Q(fixture), " --actual ", Q(out)));
  EXPECT_THAT(json.out, HasSubstr("\"pass\": true"));
}

TEST_F(CliTest, ExitsOneAndNamesTheColumnOnAMismatch) {
  // The 125 m variant against the 100 m reference: more lanes and lane-actor pairs.
  const Result compare = RunInspect(absl::StrCat(
      "compare --expected ",
      Q(FixturePath("fixtures/preprocess/0a1e6f0a-1817-4a98-b02e-db8c9327d151")), " --actual ",
      Q(FixturePath("fixtures/preprocess/0a1e6f0a-1817-4a98-b02e-db8c9327d151_r125"))));
  EXPECT_EQ(compare.exit_code, 1);
  EXPECT_THAT(compare.out, HasSubstr("FAIL"));
  EXPECT_THAT(compare.out, HasSubstr("lane_edges"));
  EXPECT_THAT(compare.err, HasSubstr("mismatches"));
}

TEST_F(CliTest, WritesOsmLanesThatCompareCleanWithTheFixture) {
  const std::filesystem::path out = FreshTempDir();
  const Result lanes = RunInspect(absl::StrCat(
      "osm-lanes --osm ",
      Q(FixturePath("data/osm/derived/7fab2350-7eaf-3b7e-a39d-6937a4c1bede.derived.osm")),
      " --scene ", Q(FixturePath(kPitScene)), " --name derived --out ", Q(out)));
  ASSERT_EQ(lanes.exit_code, 0) << lanes.err;
  EXPECT_TRUE(std::filesystem::exists(out / "lanes_derived.csv"));
  EXPECT_TRUE(std::filesystem::exists(out / "markers_derived.csv"));
  const Result compare = RunInspect(
      absl::StrCat("compare --expected ",
                   Q(FixturePath("fixtures/osm/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000")),
                   " --actual ", Q(out)));
  EXPECT_EQ(compare.exit_code, 0) << compare.out << compare.err;
}

TEST_F(CliTest, DrawsAnSvgWithAnOsmMap) {
  const std::filesystem::path svg = FreshTempDir() / "scene.svg";
  const Result result =
      RunInspect(absl::StrCat("svg --scene ", Q(FixturePath(kPitScene)), " --map-source osm --osm ",
                              Q(FixturePath("data/osm/navmap/pit_bloomfield.navmap.osm")),
                              " --map-radius 125 --out ", Q(svg)));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const std::string text = ReadFile(svg);
  EXPECT_THAT(text, StartsWith("<svg"));
  EXPECT_THAT(text, HasSubstr("intersection"));
  EXPECT_THAT(text, HasSubstr("receptive field"));
  EXPECT_THAT(text, HasSubstr("</svg>"));
}

TEST_F(CliTest, ReportsAMissingSceneFileOnOneLine) {
  const std::filesystem::path empty = FreshTempDir();
  const Result result =
      RunInspect(absl::StrCat("preprocess --scene ", Q(empty), " --out ", Q(FreshTempDir())));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(Lines(result.err), 1) << result.err;
  EXPECT_THAT(result.err, HasSubstr((empty / "scenario.csv").string()));
  EXPECT_EQ(result.out, "");
}

TEST_F(CliTest, ReportsAMissingHdMapOnOneLine) {
  const std::filesystem::path scene = FreshTempDir();
  std::filesystem::copy(FixturePath(kAv2Scene) / "scenario.csv", scene / "scenario.csv");
  const Result result =
      RunInspect(absl::StrCat("preprocess --scene ", Q(scene), " --out ", Q(FreshTempDir())));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(Lines(result.err), 1) << result.err;
  EXPECT_THAT(result.err, HasSubstr("log_map_archive_"));
}

TEST_F(CliTest, ReportsAScenarioColumnThatIsMissingOrNotNumeric) {
  const std::string original = ReadFile(FixturePath(kAv2Scene) / "scenario.csv");
  const std::filesystem::path scene = FreshTempDir();
  WriteFile(scene / "scenario.csv", absl::StrReplaceAll(original, {{"position_y", "pos_y"}}));
  Result result = RunInspect(absl::StrCat("preprocess --scene ", Q(scene),
                                          " --map-source none --out ", Q(FreshTempDir())));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(Lines(result.err), 1) << result.err;
  EXPECT_THAT(result.err, HasSubstr("scenario.csv"));
  EXPECT_THAT(result.err, HasSubstr("position_y"));

  // Line 3 of the file: the second data row gets a position_x that is not a number.
  std::vector<std::string> lines = absl::StrSplit(original, '\n');
  std::vector<std::string> header = absl::StrSplit(lines[0], ',');
  std::vector<std::string> cells = absl::StrSplit(lines[2], ',');
  const size_t column = std::find(header.begin(), header.end(), "position_x") - header.begin();
  cells[column] = "12.5m";
  lines[2] = absl::StrJoin(cells, ",");
  WriteFile(scene / "scenario.csv", absl::StrJoin(lines, "\n"));
  result = RunInspect(absl::StrCat("preprocess --scene ", Q(scene), " --map-source none --out ",
                                   Q(FreshTempDir())));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(Lines(result.err), 1) << result.err;
  EXPECT_THAT(result.err, HasSubstr("scenario.csv:3"));
  EXPECT_THAT(result.err, HasSubstr("position_x"));
}

TEST_F(CliTest, ReportsAnOsmFileThatDoesNotCoverTheScene) {
  // The Miami road graph read into a Pittsburgh scene: no road anywhere near its agents.
  const std::filesystem::path osm = FixturePath("data/osm/navmap/mia_edgewater.navmap.osm");
  Result result = RunInspect(absl::StrCat("osm-lanes --osm ", Q(osm), " --scene ",
                                          Q(FixturePath(kPitScene)), " --out ", Q(FreshTempDir())));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(Lines(result.err), 1) << result.err;
  EXPECT_THAT(result.err, HasSubstr(osm.string()));
  EXPECT_THAT(result.err, HasSubstr("does not cover the scene"));
  result =
      RunInspect(absl::StrCat("preprocess --scene ", Q(FixturePath(kPitScene)),
                              " --map-source osm --osm ", Q(osm), " --out ", Q(FreshTempDir())));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_THAT(result.err, HasSubstr("does not cover the scene"));
}

TEST_F(CliTest, ReportsACompareInputCellThatIsNotNumeric) {
  const std::filesystem::path fixture =
      FixturePath("fixtures/preprocess/0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  const std::filesystem::path actual = FreshTempDir();
  std::filesystem::copy(fixture, actual, std::filesystem::copy_options::recursive);
  std::string lanes = ReadFile(actual / "lanes.csv");
  const size_t second_row = lanes.find('\n', lanes.find('\n') + 1) + 1;
  lanes.replace(second_row, lanes.find(',', second_row) - second_row, "one");
  WriteFile(actual / "lanes.csv", lanes);
  const Result result =
      RunInspect(absl::StrCat("compare --expected ", Q(fixture), " --actual ", Q(actual)));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(Lines(result.err), 1) << result.err;
  EXPECT_THAT(result.err, HasSubstr("lanes.csv:3: column lane"));
}

// The map as the lanelet2 subcommand reads it without a scene: in the frame its nodes declare.
map::Lanelet2Map ReadInOwnFrame(const std::filesystem::path& file) {
  const absl::StatusOr<geo::CityFrameParams> frame = map::Lanelet2OwnFrame(ReadFile(file));
  EXPECT_TRUE(frame.ok()) << frame.status();
  absl::StatusOr<map::Lanelet2Map> lanelet2 =
      map::LoadLanelet2File(file, frame.value_or(geo::CityFrameParams{}));
  EXPECT_TRUE(lanelet2.ok()) << lanelet2.status();
  return lanelet2.ok() ? *std::move(lanelet2) : map::Lanelet2Map{};
}

CsvTable ReadTable(const std::filesystem::path& file) {
  absl::StatusOr<CsvTable> table = CsvTable::Read(file);
  EXPECT_TRUE(table.ok()) << table.status();
  return table.ok() ? *std::move(table) : CsvTable{};
}

// Whether the SVG parses as XML (Python's parser) and names no NaN.
void ExpectWellFormedSvg(const std::filesystem::path& svg) {
  const std::string check = absl::StrCat(
      "/usr/bin/python3 -c 'import sys, xml.etree.ElementTree as E; E.parse(sys.argv[1])' ",
      Q(svg));
  EXPECT_EQ(std::system(check.c_str()), 0) << svg << " is not well-formed XML";
  std::string text = ReadFile(svg);
  std::transform(text.begin(), text.end(), text.begin(), [](char c) { return std::tolower(c); });
  EXPECT_THAT(text, ::testing::Not(HasSubstr("nan")));
}

class Lanelet2CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* file : {kKarlsruheMap, kAutowareMap, kAv2Scene}) {
      if (!std::filesystem::exists(FixturePath(file))) {
        GTEST_SKIP() << "shared data missing (set HIVT_SHARED_DIR): " << FixturePath(file);
      }
    }
  }
};

TEST_F(Lanelet2CliTest, WritesEveryLaneletAndEverySegmentOfTheKarlsruheMapAndAnSvg) {
  const std::filesystem::path map_file = FixturePath(kKarlsruheMap);
  const std::filesystem::path out = FreshTempDir();
  const Result result = RunInspect(absl::StrCat("lanelet2 --map ", Q(map_file), " --out ", Q(out)));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(result.err, "");
  EXPECT_THAT(result.out, HasSubstr("the map's own"));
  EXPECT_THAT(result.out, HasSubstr("crosswalk 8"));
  const map::Lanelet2Map lanelet2 = ReadInOwnFrame(map_file);

  const CsvTable lanelets = ReadTable(out / "lanelets.csv");
  EXPECT_EQ(lanelets.num_rows(), 371u) << "one row per lanelet relation of the file";
  ASSERT_EQ(lanelets.num_rows(), lanelet2.lanelets.size());
  std::set<int64_t> kept;
  for (size_t row = 0; row < lanelets.num_rows(); ++row) {
    const map::LaneletInfo& info = lanelet2.lanelets[row];
    EXPECT_EQ(lanelets.Int(row, "id").value_or(0), info.id);
    EXPECT_EQ(lanelets.Text(row, "subtype"), info.subtype);
    EXPECT_EQ(lanelets.Text(row, "intersection_rule"),
              map::IntersectionRuleName(info.intersection_rule));
    EXPECT_EQ(lanelets.Int(row, "kept").value_or(-1), info.kept ? 1 : 0);
    EXPECT_EQ(lanelets.Int(row, "opposite_lane_id").value_or(-1), info.opposite_lane_id);
    if (info.kept) kept.insert(info.id);
    if (info.opposite_lane_id != 0) kept.insert(info.opposite_lane_id);
  }

  const CsvTable features = ReadTable(out / "lane_features.csv");
  EXPECT_EQ(features.num_rows(), static_cast<size_t>(lanelet2.lanes.index.num_segments()));
  for (size_t row = 0; row < features.num_rows(); ++row) {
    const int64_t lane = features.Int(row, "polyline_id").value_or(0);
    ASSERT_EQ(kept.count(lane), 1u) << "lane " << lane << " is no kept lanelet's";
  }
  ExpectWellFormedSvg(out / "map.svg");
  EXPECT_THAT(ReadFile(out / "map.svg"), HasSubstr("crosswalk"));
}

TEST_F(Lanelet2CliTest, ReadsTheAutowareMapFromLocalXyInItsOwnMgrsFrame) {
  const std::filesystem::path map_file = FixturePath(kAutowareMap);
  const std::filesystem::path out = FreshTempDir();
  const Result result = RunInspect(absl::StrCat("lanelet2 --map ", Q(map_file), " --out ", Q(out)));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const map::Lanelet2Map lanelet2 = ReadInOwnFrame(map_file);
  ASSERT_GT(lanelet2.report.nodes_from_local_xy, 0);
  EXPECT_THAT(result.out, HasSubstr(absl::StrCat(lanelet2.report.nodes_from_local_xy,
                                                 " from local_x/local_y, 0 from lat/lon")));
  EXPECT_THAT(result.out, HasSubstr(absl::StrCat("frame ", lanelet2.frame.code)));
  EXPECT_EQ(ReadTable(out / "lanelets.csv").num_rows(), lanelet2.lanelets.size());
  ExpectWellFormedSvg(out / "map.svg");
}

TEST_F(Lanelet2CliTest, GivesASceneTheLaneFeaturesOfItsHdMapThroughItsLanelet2Conversion) {
  const std::filesystem::path scene_dir = FixturePath(kAv2Scene);
  const std::filesystem::path scenario = scene_dir / "scenario.csv";
  const absl::StatusOr<scene::ScenarioFile> scene = scene::ReadScenarioCsv(scenario);
  ASSERT_TRUE(scene.ok()) << scene.status();
  const absl::StatusOr<std::filesystem::path> hd_file = scene::FindHdMapFile(scene_dir);
  ASSERT_TRUE(hd_file.ok()) << hd_file.status();
  const absl::StatusOr<map::HdMap> hd_map = map::LoadHdMapFile(*hd_file);
  ASSERT_TRUE(hd_map.ok()) << hd_map.status();
  const absl::StatusOr<geo::CityFrameParams> frame = geo::FindAv2CityFrame(scene->scene.region);
  ASSERT_TRUE(frame.ok()) << frame.status();
  const absl::StatusOr<map_tool::Lanelet2Conversion> converted =
      map_tool::ConvertAv2ToLanelet2(*hd_map, *frame);
  ASSERT_TRUE(converted.ok()) << converted.status();
  const std::filesystem::path map_file = FreshTempDir() / "scene_map.osm";
  WriteFile(map_file, converted->osm_xml);

  const std::filesystem::path out = FreshTempDir();
  const Result result = RunInspect(
      absl::StrCat("lanelet2 --map ", Q(map_file), " --scene ", Q(scenario), " --out ", Q(out)));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_THAT(result.out, HasSubstr("the scene's city"));
  EXPECT_THAT(result.out, HasSubstr(" from local_x/local_y, 0 from lat/lon"));
  // Lanelet2 lanes reach the model as HD lanes do: the same features, bit for bit.
  const std::filesystem::path hd_out = FreshTempDir();
  const Result hd =
      RunInspect(absl::StrCat("preprocess --scene ", Q(scene_dir), " --out ", Q(hd_out)));
  ASSERT_EQ(hd.exit_code, 0) << hd.err;
  const std::string features = ReadFile(out / "lane_features.csv");
  EXPECT_GT(Lines(features), 100);
  EXPECT_EQ(features, ReadFile(hd_out / "lanes.csv"));
  ExpectWellFormedSvg(out / "map.svg");
  EXPECT_THAT(ReadFile(out / "map.svg"), HasSubstr("reference"));
}

TEST(Lanelet2CliErrorTest, ReportsAMissingMapFileOnOneLine) {
  const std::filesystem::path missing = FreshTempDir() / "no_such_map.osm";
  const Result result =
      RunInspect(absl::StrCat("lanelet2 --map ", Q(missing), " --out ", Q(FreshTempDir())));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_EQ(Lines(result.err), 1) << result.err;
  EXPECT_THAT(result.err, HasSubstr(missing.string()));
  EXPECT_EQ(result.out, "");
}

TEST(Lanelet2CliErrorTest, ReportsAMalformedMapWithTheParsersMessage) {
  const std::filesystem::path dir = FreshTempDir();
  // XML that does not parse, and a lanelet with a left bound only.
  const std::filesystem::path broken = dir / "broken.osm";
  WriteFile(broken, "<osm version='0.6'><node id='1' lat='49.0' lon='8.4'>");
  const std::filesystem::path one_bound = dir / "one_bound.osm";
  WriteFile(one_bound,
            "<osm version='0.6'>\n"
            "<node id='1' lat='49.0' lon='8.4'/><node id='2' lat='49.0001' lon='8.4'/>\n"
            "<way id='10'><nd ref='1'/><nd ref='2'/></way>\n"
            "<relation id='100'><member type='way' ref='10' role='left'/>"
            "<tag k='type' v='lanelet'/><tag k='subtype' v='road'/></relation>\n"
            "</osm>\n");
  const absl::Status broken_status = map::Lanelet2OwnFrame(ReadFile(broken)).status();
  ASSERT_FALSE(broken_status.ok());
  const absl::StatusOr<geo::CityFrameParams> one_bound_frame =
      map::Lanelet2OwnFrame(ReadFile(one_bound));
  ASSERT_TRUE(one_bound_frame.ok()) << one_bound_frame.status();
  const absl::Status one_bound_status = map::LoadLanelet2File(one_bound, *one_bound_frame).status();
  ASSERT_FALSE(one_bound_status.ok());
  EXPECT_THAT(one_bound_status.message(), HasSubstr("relation 100"));

  for (const auto& [file, message] :
       {std::pair(broken, std::string(StatusDetail(broken_status))),
        std::pair(one_bound, std::string(one_bound_status.message()))}) {
    const Result result =
        RunInspect(absl::StrCat("lanelet2 --map ", Q(file), " --out ", Q(FreshTempDir())));
    EXPECT_EQ(result.exit_code, 1) << file;
    EXPECT_EQ(Lines(result.err), 1) << result.err;
    EXPECT_THAT(result.err, HasSubstr(file.string()));
    EXPECT_THAT(result.err, HasSubstr(message));
  }
}

}  // namespace
}  // namespace hivt::inspect
