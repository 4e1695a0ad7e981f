// The hivt-inspect binary end to end: exit codes (0 ok, 1 failure or mismatch, 2 usage), results on
// stdout, one-line errors on stderr naming the file, row and column.
#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <absl/strings/str_replace.h>
#include <absl/strings/str_split.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include "inspect/inspect_test_support.h"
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

}  // namespace
}  // namespace hivt::inspect
