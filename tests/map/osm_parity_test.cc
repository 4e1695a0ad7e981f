// Parity of the OSM pipeline (osm_loader + osm_lanes + LaneIndex selection) with the reference
// outputs in fixtures/osm: every scene, every OSM source, and the encodings that must agree.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/csv.h"
#include "geo/city_frame.h"
#include "map/lane_index.h"
#include "map/osm_lanes.h"
#include "support/fixture_paths.h"

namespace hivt::map {
namespace {

using ::hivt::testing::FixtureDirectories;
using ::hivt::testing::FixturePath;
using ::hivt::testing::HoldsTheFixtureSet;
using ::hivt::testing::OsmFixtureSceneNames;

// fixtures/osm/README.md "Tolerances": positions and vectors 1e-4 m (the CSVs have 6 decimals;
// PROJ and float order differ from the Python reference far below that), flags exact, row set
// exact except within 1e-4 m of the radius (rounding at the boundary).
constexpr double kTolM = 1e-4;
constexpr double kRadiusM = 125.0;
constexpr double kHdParityRadiusM = 100.0;
constexpr int kCurrentStep = 49;  // scene::kNowStep, which map's tests cannot include

// The rows of a CSV as column name -> text.
std::vector<std::map<std::string, std::string>> ReadCsv(const std::filesystem::path& file) {
  absl::StatusOr<CsvTable> table = CsvTable::Read(file);
  EXPECT_TRUE(table.ok()) << table.status();
  std::vector<std::map<std::string, std::string>> rows;
  for (size_t r = 0; table.ok() && r < table->num_rows(); ++r) rows.push_back(table->NamedRow(r));
  return rows;
}

// Agents with a row at the current step (spec section 9). The scenario through the CSV reader,
// not the scene library: map must not depend on scene, not even in its tests.
std::vector<Point2> AgentsAtCurrentStep(const std::filesystem::path& scenario) {
  std::vector<Point2> agents;
  for (const auto& row : ReadCsv(scenario)) {
    if (std::stoi(row.at("timestep")) != kCurrentStep) continue;
    agents.push_back(Point2{std::stod(row.at("position_x")), std::stod(row.at("position_y"))});
  }
  return agents;
}

struct LaneRow {
  int64_t way_id = 0;
  int segment = 0;
  Point2 start;
  Point2 vector;
  int is_intersection = 0;
  int turn_direction = 0;
  int traffic_control = 0;
  int oneway = 0;
  double min_agent_dist = 0.0;
};
using RowKey = std::pair<int64_t, int>;

std::map<RowKey, LaneRow> ReadLaneRows(const std::filesystem::path& file) {
  std::map<RowKey, LaneRow> rows;
  for (const auto& row : ReadCsv(file)) {
    LaneRow lane;
    lane.way_id = std::stoll(row.at("way_id"));
    lane.segment = std::stoi(row.at("segment"));
    lane.start = Point2{std::stod(row.at("start_x")), std::stod(row.at("start_y"))};
    lane.vector = Point2{std::stod(row.at("dx")), std::stod(row.at("dy"))};
    lane.is_intersection = std::stoi(row.at("is_intersection"));
    lane.turn_direction = std::stoi(row.at("turn_direction"));
    lane.traffic_control = std::stoi(row.at("traffic_control"));
    lane.oneway = std::stoi(row.at("oneway"));
    lane.min_agent_dist = std::stod(row.at("min_agent_dist"));
    rows[{lane.way_id, lane.segment}] = lane;
  }
  return rows;
}

double MinDistance(const Point2& p, const std::vector<Point2>& agents) {
  double best = INFINITY;
  for (const Point2& a : agents) best = std::min(best, std::hypot(p.x_m - a.x_m, p.y_m - a.y_m));
  return best;
}

// Our rows within `radius_m`, selected through the lane index as serving will select them.
std::map<RowKey, LaneRow> SelectRows(const OsmLanes& lanes, const std::vector<Point2>& agents,
                                     double radius_m) {
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(lanes.polylines);
  EXPECT_TRUE(index.ok()) << index.status();
  if (!index.ok()) return {};
  std::map<int64_t, bool> oneway;
  for (const LanePolyline& line : lanes.polylines) oneway[line.id] = line.oneway;
  std::map<RowKey, LaneRow> rows;
  for (const LaneSegment& s : index->Segments(index->SegmentsNear(agents, radius_m))) {
    LaneRow row;
    row.way_id = s.polyline_id;
    row.segment = s.segment_index;
    row.start = s.start_city_m;
    row.vector =
        Point2{s.end_city_m.x_m - s.start_city_m.x_m, s.end_city_m.y_m - s.start_city_m.y_m};
    row.is_intersection = s.is_intersection;
    row.oneway = oneway[s.polyline_id] ? 1 : 0;  // turn_direction, traffic_control: always 0
    row.min_agent_dist = MinDistance(s.start_city_m, agents);
    rows[{row.way_id, row.segment}] = row;
  }
  return rows;
}

std::string Describe(const RowKey& key) {
  return "way " + std::to_string(key.first) + " segment " + std::to_string(key.second);
}

// Compares row sets; returns the mismatches, at most a few per kind, so a broken build reports a
// readable summary instead of thousands of lines.
std::vector<std::string> CompareRows(const std::map<RowKey, LaneRow>& expected,
                                     const std::map<RowKey, LaneRow>& actual, double radius_m) {
  std::vector<std::string> problems;
  std::map<std::string, int> counts;
  auto report = [&](const std::string& kind, const std::string& text) {
    if (++counts[kind] <= 5) problems.push_back(kind + ": " + text);
  };
  for (const auto& [key, want] : expected) {
    auto it = actual.find(key);
    if (it == actual.end()) {
      if (std::abs(want.min_agent_dist - radius_m) > kTolM) {
        report("missing",
               Describe(key) + " (min_agent_dist " + std::to_string(want.min_agent_dist) + ")");
      }
      continue;
    }
    const LaneRow& got = it->second;
    if (std::abs(got.start.x_m - want.start.x_m) > kTolM ||
        std::abs(got.start.y_m - want.start.y_m) > kTolM) {
      report("start", Describe(key) + ": got (" + std::to_string(got.start.x_m) + ", " +
                          std::to_string(got.start.y_m) + ") want (" +
                          std::to_string(want.start.x_m) + ", " + std::to_string(want.start.y_m) +
                          ")");
    }
    if (std::abs(got.vector.x_m - want.vector.x_m) > kTolM ||
        std::abs(got.vector.y_m - want.vector.y_m) > kTolM) {
      report("vector", Describe(key) + ": got (" + std::to_string(got.vector.x_m) + ", " +
                           std::to_string(got.vector.y_m) + ") want (" +
                           std::to_string(want.vector.x_m) + ", " +
                           std::to_string(want.vector.y_m) + ")");
    }
    if (got.is_intersection != want.is_intersection) {
      report("is_intersection", Describe(key) + ": got " + std::to_string(got.is_intersection));
    }
    if (want.turn_direction != 0 || want.traffic_control != 0) {
      report("turn/traffic", Describe(key) + ": reference is non-zero");
    }
    if (got.oneway != want.oneway) {
      report("oneway", Describe(key) + ": got " + std::to_string(got.oneway));
    }
    if (std::abs(got.min_agent_dist - want.min_agent_dist) > kTolM) {
      report("min_agent_dist", Describe(key) + ": got " + std::to_string(got.min_agent_dist) +
                                   " want " + std::to_string(want.min_agent_dist));
    }
  }
  for (const auto& [key, got] : actual) {
    if (expected.count(key) == 0 && std::abs(got.min_agent_dist - radius_m) > kTolM) {
      report("extra",
             Describe(key) + " (min_agent_dist " + std::to_string(got.min_agent_dist) + ")");
    }
  }
  for (const auto& [kind, count] : counts) {
    if (count > 5) problems.push_back(kind + ": " + std::to_string(count - 5) + " more");
  }
  return problems;
}

std::string Join(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& line : lines) out += "\n  " + line;
  return out;
}

// Everything for one scene and source, loaded once per use.
absl::StatusOr<OsmLanes> LoadLanes(const std::filesystem::path& osm, const std::string& city) {
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create(city);
  if (!frame.ok()) return frame.status();
  return LoadOsmLanes(osm, **frame);
}

class OsmParityTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    dir_ = FixturePath(std::string("fixtures/osm/") + GetParam());
    if (!std::filesystem::exists(dir_ / "meta.json")) {
      GTEST_SKIP() << "OSM fixtures absent (set HIVT_SHARED_DIR): " << dir_ / "meta.json";
    }
    std::ifstream in(dir_ / "meta.json");
    meta_ = nlohmann::json::parse(in);
    const std::filesystem::path scenario = FixturePath(meta_.at("scenario").get<std::string>());
    ASSERT_TRUE(std::filesystem::exists(scenario)) << "scene absent: " << scenario;
    agents_ = AgentsAtCurrentStep(scenario);
    ASSERT_EQ(static_cast<int>(agents_.size()), meta_.at("agents_at_current_step").get<int>())
        << scenario;
  }

  std::filesystem::path dir_;
  nlohmann::json meta_;
  std::vector<Point2> agents_;
};

TEST_P(OsmParityTest, MatchesReferenceLanesAndMarkersForEverySource) {
  const std::string city = meta_.at("city").get<std::string>();
  ASSERT_FALSE(meta_.at("sources").empty()) << dir_;
  for (const auto& [source, spec] : meta_.at("sources").items()) {
    SCOPED_TRACE("source " + source);
    const std::filesystem::path osm = FixturePath(spec.at("osm").get<std::string>());
    absl::StatusOr<OsmLanes> lanes = LoadLanes(osm, city);
    ASSERT_TRUE(lanes.ok()) << lanes.status();

    // Lanes within 125 m: the reference's row set.
    const std::map<RowKey, LaneRow> expected =
        ReadLaneRows(dir_ / spec.at("lanes").get<std::string>());
    const std::map<RowKey, LaneRow> actual = SelectRows(*lanes, agents_, kRadiusM);
    const std::vector<std::string> problems = CompareRows(expected, actual, kRadiusM);
    EXPECT_TRUE(problems.empty()) << GetParam() << " " << source << ": " << expected.size()
                                  << " reference rows, " << actual.size() << " ours"
                                  << Join(problems);
    EXPECT_EQ(static_cast<int64_t>(actual.size()),
              spec.at("r125").at("num_segments").get<int64_t>());

    // The 100 m selection (HD parity radius) is a subset with its own published counts.
    const std::map<RowKey, LaneRow> r100 = SelectRows(*lanes, agents_, kHdParityRadiusM);
    EXPECT_EQ(static_cast<int64_t>(r100.size()), spec.at("r100").at("num_segments").get<int64_t>());
    int64_t r100_intersections = 0;
    double sum_length = 0.0;
    for (const auto& [key, row] : r100) {
      r100_intersections += row.is_intersection;
      sum_length += std::hypot(row.vector.x_m, row.vector.y_m);
    }
    EXPECT_EQ(r100_intersections, spec.at("r100").at("num_intersection_segments").get<int64_t>());
    EXPECT_NEAR(sum_length, spec.at("r100").at("sum_length").get<double>(),
                kTolM * std::max<size_t>(1, r100.size()));

    // Every marker of the file, by id.
    const std::vector<std::map<std::string, std::string>> markers =
        ReadCsv(dir_ / spec.at("markers").get<std::string>());
    ASSERT_EQ(lanes->markers.size(), markers.size());
    EXPECT_EQ(static_cast<int64_t>(markers.size()), spec.at("num_markers").get<int64_t>());
    for (size_t i = 0; i < markers.size(); ++i) {
      EXPECT_EQ(lanes->markers[i].node_id, std::stoll(markers[i].at("node_id"))) << "marker " << i;
      EXPECT_NEAR(lanes->markers[i].position_city_m.x_m, std::stod(markers[i].at("x")), kTolM)
          << "marker " << markers[i].at("node_id");
      EXPECT_NEAR(lanes->markers[i].position_city_m.y_m, std::stod(markers[i].at("y")), kTolM)
          << "marker " << markers[i].at("node_id");
    }

    // Other encodings of the same data must give identical output (the Austin PBF).
    if (spec.contains("same_output_for")) {
      for (const auto& other : spec.at("same_output_for")) {
        const std::filesystem::path other_osm = FixturePath(other.get<std::string>());
        SCOPED_TRACE("same_output_for " + other_osm.string());
        absl::StatusOr<OsmLanes> twin = LoadLanes(other_osm, city);
        ASSERT_TRUE(twin.ok()) << twin.status();
        const std::map<RowKey, LaneRow> twin_rows = SelectRows(*twin, agents_, kRadiusM);
        EXPECT_TRUE(CompareRows(expected, twin_rows, kRadiusM).empty());
        ASSERT_EQ(twin->polylines.size(), lanes->polylines.size());
        for (size_t p = 0; p < lanes->polylines.size(); ++p) {
          const LanePolyline& a = lanes->polylines[p];
          const LanePolyline& b = twin->polylines[p];
          ASSERT_EQ(a.id, b.id) << p;
          ASSERT_EQ(a.first_segment_index, b.first_segment_index) << a.id;
          ASSERT_EQ(a.segment_is_intersection, b.segment_is_intersection) << a.id;
          ASSERT_EQ(a.points_city_m.size(), b.points_city_m.size()) << a.id;
          for (size_t k = 0; k < a.points_city_m.size(); ++k) {
            // Both encodings hold the same 1e-7 degree integers, so equality is exact.
            ASSERT_EQ(a.points_city_m[k].x_m, b.points_city_m[k].x_m) << a.id << " point " << k;
            ASSERT_EQ(a.points_city_m[k].y_m, b.points_city_m[k].y_m) << a.id << " point " << k;
          }
        }
        EXPECT_EQ(twin->report.num_markers, lanes->report.num_markers);
      }
    }
  }
}

std::string SceneTestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  std::replace(name.begin(), name.end(), '-', '_');
  return name;
}

INSTANTIATE_TEST_SUITE_P(AllScenes, OsmParityTest,
                         ::testing::ValuesIn(FixtureDirectories("fixtures/osm", "meta.json")),
                         SceneTestName);

TEST(OsmParityCoverageTest, TheFixtureRootHoldsEveryReferenceSceneOrTheBundledPart) {
  EXPECT_TRUE(HoldsTheFixtureSet("fixtures/osm", "meta.json", OsmFixtureSceneNames()));
}

}  // namespace
}  // namespace hivt::map
