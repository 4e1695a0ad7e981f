// compare: tolerances, wrap-around angles, near-threshold exemptions and input errors, on copies of
// shared fixtures edited cell by cell.
#include "inspect/compare.h"

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <absl/strings/str_join.h>
#include <absl/strings/str_split.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "inspect/inspect_test_support.h"
#include "support/fixture_paths.h"

namespace hivt::inspect {
namespace {

using ::hivt::testing::FixturePath;
using testing::FreshTempDir;
using ::testing::HasSubstr;
using testing::ReadFile;
using testing::WriteFile;

// Scenes whose meta.json lists near-threshold pairs (see the fixture README).
constexpr const char* kNearScene = "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s020";
constexpr const char* kOsmScene = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";

// A copy of a fixture directory to edit.
std::filesystem::path CopyFixture(const std::string& relative) {
  const std::filesystem::path source = FixturePath(relative);
  const std::filesystem::path copy = FreshTempDir() / "copy";
  std::filesystem::copy(source, copy, std::filesystem::copy_options::recursive);
  std::filesystem::remove(copy / "features.pt");
  return copy;
}

// Rewrites one cell (data row `row`, 0-based) of a CSV file.
void EditCell(const std::filesystem::path& file, size_t row, const std::string& column,
              const std::function<std::string(const std::string&)>& edit) {
  std::vector<std::string> lines = absl::StrSplit(ReadFile(file), '\n');
  const std::vector<std::string> header = absl::StrSplit(lines[0], ',');
  const auto at = std::find(header.begin(), header.end(), column);
  ASSERT_NE(at, header.end()) << file << ": no column " << column;
  ASSERT_LT(row + 1, lines.size()) << file;
  std::vector<std::string> cells = absl::StrSplit(lines[row + 1], ',');
  std::string& cell = cells[static_cast<size_t>(at - header.begin())];
  cell = edit(cell);
  lines[row + 1] = absl::StrJoin(cells, ",");
  WriteFile(file, absl::StrJoin(lines, "\n"));
}

std::function<std::string(const std::string&)> Add(double delta) {
  return [delta](const std::string& cell) { return std::to_string(std::stod(cell) + delta); };
}

const ColumnResult* Find(const CompareReport& report, const std::string& file,
                         const std::string& column) {
  for (const ColumnResult& c : report.columns) {
    if (c.file == file && c.column == column) return &c;
  }
  return nullptr;
}

class CompareTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const std::string& dir : {std::string("fixtures/preprocess/") + kNearScene,
                                   std::string("fixtures/osm/") + kOsmScene}) {
      if (!std::filesystem::exists(FixturePath(dir))) {
        GTEST_SKIP() << "shared fixture missing (set HIVT_SHARED_DIR): " << FixturePath(dir);
      }
    }
  }
  std::filesystem::path Fixture() const {
    return FixturePath(std::string("fixtures/preprocess/") + kNearScene);
  }
  CompareReport Compare(const std::filesystem::path& expected, const std::filesystem::path& actual,
                        const CompareOptions& options = {}) {
    absl::StatusOr<CompareReport> report = CompareDirectories(expected, actual, options);
    EXPECT_TRUE(report.ok()) << report.status();
    return report.ok() ? *report : CompareReport{};
  }
};

TEST_F(CompareTest, FindsAFixtureCleanAgainstItself) {
  const CompareReport preprocess = Compare(Fixture(), Fixture());
  EXPECT_TRUE(preprocess.ok()) << FormatReport(preprocess);
  EXPECT_EQ(preprocess.kind, "preprocess");
  const std::filesystem::path osm = FixturePath(std::string("fixtures/osm/") + kOsmScene);
  const CompareReport lanes = Compare(osm, osm);
  EXPECT_TRUE(lanes.ok()) << FormatReport(lanes);
  EXPECT_EQ(lanes.kind, "osm");
}

TEST_F(CompareTest, AcceptsPositionsWithinTheToleranceAndReportsTheWorstBeyondIt) {
  const std::filesystem::path actual =
      CopyFixture(std::string("fixtures/preprocess/") + kNearScene);
  EditCell(actual / "agent_steps.csv", 10, "pos_x", Add(5e-5));
  CompareReport report = Compare(Fixture(), actual);
  EXPECT_TRUE(report.ok()) << FormatReport(report);
  EditCell(actual / "agent_steps.csv", 20, "pos_y", Add(3e-4));
  report = Compare(Fixture(), actual);
  EXPECT_FALSE(report.ok());
  const ColumnResult* pos_y = Find(report, "agent_steps.csv", "pos_y");
  ASSERT_NE(pos_y, nullptr);
  EXPECT_EQ(pos_y->mismatches, 1);
  EXPECT_NEAR(pos_y->worst, 3e-4, 2e-6);
  EXPECT_THAT(FormatReport(report), HasSubstr("FAIL"));
}

TEST_F(CompareTest, ComparesAnglesThroughWrap) {
  const std::filesystem::path actual =
      CopyFixture(std::string("fixtures/preprocess/") + kNearScene);
  EditCell(actual / "agents.csv", 3, "rotate_angle", Add(2 * M_PI));
  EXPECT_TRUE(Compare(Fixture(), actual).ok());
  EditCell(actual / "agents.csv", 3, "heading_city", Add(1e-5));
  const CompareReport report = Compare(Fixture(), actual);
  EXPECT_FALSE(report.ok());
  EXPECT_EQ(Find(report, "agents.csv", "heading_city")->mismatches, 1);
}

TEST_F(CompareTest, ExemptsTheListedNearThresholdLaneActorPairOnly) {
  // meta.json lists [512, 51, 99.99988...]: lane 512 and node 51 may or may not be paired.
  const std::filesystem::path actual =
      CopyFixture(std::string("fixtures/preprocess/") + kNearScene);
  auto drop_pair = [&](size_t lane, size_t node) {
    EditCell(actual / "lanes.csv", lane, "agents", [node](std::string agents) {
      agents[node] = agents[node] == '1' ? '0' : '1';
      return agents;
    });
    EditCell(actual / "lanes.csv", lane, "num_agent_edges",
             [](const std::string& c) { return std::to_string(std::stoi(c) - 1); });
    EditCell(actual / "agents.csv", node, "lane_edges",
             [](const std::string& c) { return std::to_string(std::stoi(c) - 1); });
  };
  ASSERT_EQ(ReadFile(Fixture() / "lanes.csv").find("\n512,") != std::string::npos, true);
  drop_pair(512, 51);
  CompareReport report = Compare(Fixture(), actual);
  EXPECT_TRUE(report.ok()) << FormatReport(report);
  EXPECT_GT(Find(report, "lanes.csv", "agents")->exempt, 0);
  // Lane 0 pairs with node 1 in the fixture? Flip some pair that is not listed instead.
  EditCell(actual / "lanes.csv", 0, "agents", [](std::string agents) {
    agents[0] = agents[0] == '1' ? '0' : '1';
    return agents;
  });
  report = Compare(Fixture(), actual);
  EXPECT_FALSE(report.ok());
  EXPECT_EQ(Find(report, "lanes.csv", "agents")->mismatches, 1);
}

TEST_F(CompareTest, ExemptsTheListedNearThresholdAgentAgentEdgesInTheCounts) {
  // meta.json lists [6, 10, 26, 49.99998...] and [6, 26, 10, ...]: two edges at step 6.
  const std::filesystem::path actual =
      CopyFixture(std::string("fixtures/preprocess/") + kNearScene);
  auto minus_one = [](const std::string& c) { return std::to_string(std::stoi(c) - 1); };
  EditCell(actual / "aa_steps.csv", 6, "edges", minus_one);
  EditCell(actual / "aa_steps.csv", 6, "in_degree", [](const std::string& text) {
    std::vector<std::string> counts = absl::StrSplit(text, ' ');
    counts[26] = std::to_string(std::stoi(counts[26]) - 1);
    return absl::StrJoin(counts, " ");
  });
  CompareReport report = Compare(Fixture(), actual);
  EXPECT_TRUE(report.ok()) << FormatReport(report);
  EditCell(actual / "aa_steps.csv", 7, "edges", minus_one);
  report = Compare(Fixture(), actual);
  EXPECT_FALSE(report.ok());
  EXPECT_EQ(Find(report, "aa_steps.csv", "edges")->mismatches, 1);
}

TEST_F(CompareTest, ExemptsOsmRowsAtTheRadiusOnly) {
  const std::string relative = std::string("fixtures/osm/") + kOsmScene;
  const std::filesystem::path expected = CopyFixture(relative);
  const std::filesystem::path actual = FreshTempDir();
  std::filesystem::copy(expected, actual, std::filesystem::copy_options::recursive);
  // Row 0 of the derived lanes: put it at the radius in the reference, drop it from the actual.
  EditCell(expected / "lanes_derived.csv", 0, "min_agent_dist",
           [](const std::string&) { return std::string("124.999950"); });
  std::vector<std::string> lines = absl::StrSplit(ReadFile(actual / "lanes_derived.csv"), '\n');
  lines.erase(lines.begin() + 1);
  WriteFile(actual / "lanes_derived.csv", absl::StrJoin(lines, "\n"));
  CompareReport report = Compare(expected, actual);
  EXPECT_TRUE(report.ok()) << FormatReport(report);
  // The next row is 5 m from an agent: its absence is a mismatch.
  lines.erase(lines.begin() + 1);
  WriteFile(actual / "lanes_derived.csv", absl::StrJoin(lines, "\n"));
  report = Compare(expected, actual);
  EXPECT_FALSE(report.ok());
  EXPECT_EQ(Find(report, "lanes_derived.csv", "(rows)")->mismatches, 1);
}

TEST_F(CompareTest, ComparesOnlyTheOsmSourcesTheActualDirectoryHolds) {
  const std::filesystem::path expected = FixturePath(std::string("fixtures/osm/") + kOsmScene);
  const std::filesystem::path actual = FreshTempDir();
  std::filesystem::copy(expected / "lanes_real.csv", actual / "lanes_real.csv");
  std::filesystem::copy(expected / "markers_real.csv", actual / "markers_real.csv");
  const CompareReport report = Compare(expected, actual);
  EXPECT_TRUE(report.ok()) << FormatReport(report);
  EXPECT_THAT(FormatReport(report), HasSubstr("lanes_derived.csv: not in"));
  const absl::StatusOr<CompareReport> none = CompareDirectories(expected, FreshTempDir());
  EXPECT_FALSE(none.ok());
}

TEST_F(CompareTest, NamesFileLineAndColumnOfANonNumericCell) {
  const std::filesystem::path actual =
      CopyFixture(std::string("fixtures/preprocess/") + kNearScene);
  EditCell(actual / "agents.csv", 2, "rotate_angle",
           [](const std::string&) { return std::string("abc"); });
  const absl::StatusOr<CompareReport> report = CompareDirectories(Fixture(), actual);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(report.status().message(), HasSubstr("agents.csv:4: column rotate_angle"));
}

TEST_F(CompareTest, NamesAMissingColumnAndAMissingFile) {
  const std::filesystem::path actual =
      CopyFixture(std::string("fixtures/preprocess/") + kNearScene);
  std::string future = ReadFile(actual / "future.csv");
  future.replace(future.find("y_y"), 3, "y_z");
  WriteFile(actual / "future.csv", future);
  absl::StatusOr<CompareReport> report = CompareDirectories(Fixture(), actual);
  ASSERT_FALSE(report.ok());
  EXPECT_THAT(report.status().message(), HasSubstr("future.csv:1: column y_y: missing"));
  future.replace(future.find("y_z"), 3, "y_y");
  WriteFile(actual / "future.csv", future);
  std::filesystem::remove(actual / "lanes.csv");
  report = CompareDirectories(Fixture(), actual);
  ASSERT_FALSE(report.ok());
  EXPECT_EQ(report.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(report.status().message(), HasSubstr("lanes.csv: cannot open"));
}

}  // namespace
}  // namespace hivt::inspect
