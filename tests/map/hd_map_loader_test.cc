// Tests for map/hd_map_loader: AV2 JSON parsing, the 7.1 centerline rule, and parity of the
// centerlines with the preprocessing fixtures of every real map.
#include "map/hd_map_loader.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_split.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error_reason.h"
#include "support/fixture_paths.h"

namespace hivt::map {
namespace {

namespace fs = std::filesystem;
using ::hivt::testing::FixturePath;
using ::hivt::testing::IsBundledFixture;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr char kAv2Scene[] = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";

fs::path Av2MapPath() {
  return FixturePath(std::string("data/av2/") + kAv2Scene + "/log_map_archive_" + kAv2Scene +
                     ".json");
}

// A one-lane archive with the given boundaries, as AV2 writes it.
std::string OneLaneJson(const std::string& left, const std::string& right) {
  return R"({"lane_segments": {"7": {"id": 7, "is_intersection": true, "lane_type": "BUS",
      "left_lane_boundary": )" +
         left + R"(, "right_lane_boundary": )" + right +
         R"(, "successors": [8, 9], "predecessors": [], "left_neighbor_id": null,
      "right_neighbor_id": 6}}, "drivable_areas": {}, "pedestrian_crossings": {}})";
}

void ExpectNear3(const Point3& actual, double x, double y, double z, double tolerance,
                 const std::string& what) {
  EXPECT_NEAR(actual.x_m, x, tolerance) << what;
  EXPECT_NEAR(actual.y_m, y, tolerance) << what;
  EXPECT_NEAR(actual.z_m, z, tolerance) << what;
}

TEST(ResampleBoundaryTest, SpacesPointsEquallyAlongAStraightBoundary) {
  const std::vector<Point3> boundary = {{0, 0, 0}, {9, 0, 0}};
  const std::vector<Point3> resampled = ResampleBoundary(boundary, 10);
  ASSERT_EQ(resampled.size(), 10u);
  // Exact arithmetic up to one rounding per coordinate.
  for (int m = 0; m < 10; ++m) ExpectNear3(resampled[m], m, 0, 0, 1e-12, "m=" + std::to_string(m));
}

TEST(ResampleBoundaryTest, SpacesPointsByArcLengthAcrossUnevenSegments) {
  // 1 m then 8 m: with 10 points (1 m apart) the second point lands on the vertex.
  const std::vector<Point3> boundary = {{0, 0, 0}, {1, 0, 0}, {1, 8, 0}};
  const std::vector<Point3> resampled = ResampleBoundary(boundary, 10);
  ExpectNear3(resampled[1], 1, 0, 0, 1e-12, "vertex");
  ExpectNear3(resampled[2], 1, 1, 0, 1e-12, "first point on the long segment");
  ExpectNear3(resampled[9], 1, 8, 0, 1e-12, "end point");
}

TEST(ResampleBoundaryTest, MeasuresArcLengthInThreeDimensions) {
  // The first segment climbs 3 m over 4 m (length 5 m), the second is flat 5 m: the middle point
  // of 3 lies on the vertex only when z counts.
  const std::vector<Point3> boundary = {{0, 0, 0}, {4, 0, 3}, {9, 0, 3}};
  const std::vector<Point3> resampled = ResampleBoundary(boundary, 3);
  ExpectNear3(resampled[1], 4, 0, 3, 1e-12, "middle point");
}

TEST(ResampleBoundaryTest, DropsExactlyRepeatedConsecutivePoints) {
  // The AV2 API would divide by the zero length of the repeated pair; the spec drops it.
  const std::vector<Point3> boundary = {{0, 0, 0}, {0, 0, 0}, {9, 0, 0}, {9, 0, 0}};
  const std::vector<Point3> resampled = ResampleBoundary(boundary, 10);
  for (int m = 0; m < 10; ++m) {
    ASSERT_TRUE(std::isfinite(resampled[m].x_m)) << "m=" << m;
    ExpectNear3(resampled[m], m, 0, 0, 1e-12, "m=" + std::to_string(m));
  }
}

TEST(ResampleBoundaryTest, RepeatsASingleDistinctPoint) {
  const std::vector<Point3> boundary = {{2, 3, 4}, {2, 3, 4}};
  const std::vector<Point3> resampled = ResampleBoundary(boundary, 10);
  ASSERT_EQ(resampled.size(), 10u);
  for (const Point3& p : resampled) ExpectNear3(p, 2, 3, 4, 0.0, "copy");
}

TEST(LaneCenterlineTest, AveragesTheResampledBoundariesPointByPoint) {
  // Boundaries with different vertex counts: the mean is taken after resampling each.
  const std::vector<Point3> left = {{0, 2, 0}, {3, 2, 0}, {9, 2, 0}};
  const std::vector<Point3> right = {{0, 0, 0}, {9, 0, 0}};
  const std::vector<Point2> centerline = LaneCenterline(left, right, 10);
  ASSERT_EQ(centerline.size(), 10u);
  for (int m = 0; m < 10; ++m) {
    EXPECT_NEAR(centerline[m].x_m, m, 1e-12) << "m=" << m;
    EXPECT_NEAR(centerline[m].y_m, 1, 1e-12) << "m=" << m;
  }
}

TEST(ParseHdMapJsonTest, KeepsBoundariesTopologyAndAttributes) {
  absl::StatusOr<HdMap> map =
      ParseHdMapJson(OneLaneJson(R"([{"x": 0, "y": 2, "z": 1}, {"x": 9, "y": 2, "z": 1}])",
                                 R"([{"x": 0, "y": 0, "z": 1}, {"x": 9, "y": 0, "z": 1}])"));
  ASSERT_TRUE(map.ok()) << map.status();
  ASSERT_EQ(map->lane_segments.size(), 1u);
  const HdLaneSegment& lane = map->lane_segments[0];
  EXPECT_EQ(lane.id, 7);
  EXPECT_EQ(lane.lane_type, LaneType::kBus);
  EXPECT_TRUE(lane.is_intersection);
  EXPECT_EQ(lane.left_boundary_city_m.size(), 2u);
  EXPECT_THAT(lane.successors, ElementsAre(8, 9));
  EXPECT_TRUE(lane.predecessors.empty());
  EXPECT_FALSE(lane.left_neighbor_id.has_value());
  EXPECT_EQ(lane.right_neighbor_id, 6);
  ASSERT_EQ(map->centerlines.size(), 1u);
  EXPECT_EQ(map->centerlines[0].id, 7);
  EXPECT_EQ(map->centerlines[0].points_city_m.size(), 10u);
  EXPECT_THAT(map->centerlines[0].segment_is_intersection, ::testing::Each(1));
  EXPECT_EQ(map->index.num_segments(), 9);
}

TEST(ParseHdMapJsonTest, RejectsTextThatIsNotJson) {
  absl::StatusOr<HdMap> map = ParseHdMapJson("{\"lane_segments\": ");
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReasonOf(map.status()), ErrorReason::kInvalidMap);
}

TEST(ParseHdMapJsonTest, NamesTheFieldOfANonNumericCoordinate) {
  absl::StatusOr<HdMap> map =
      ParseHdMapJson(OneLaneJson(R"([{"x": 0, "y": 2, "z": 1}, {"x": "9", "y": 2, "z": 1}])",
                                 R"([{"x": 0, "y": 0, "z": 1}])"));
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(map.status().message(),
              HasSubstr("lane_segments[\"7\"].left_lane_boundary[1].x: expected a number"));
}

TEST(ParseHdMapJsonTest, RejectsAnEmptyBoundary) {
  absl::StatusOr<HdMap> map = ParseHdMapJson(OneLaneJson("[]", R"([{"x": 0, "y": 0, "z": 1}])"));
  EXPECT_THAT(map.status().message(), HasSubstr("left_lane_boundary: empty"));
}

TEST(ParseHdMapJsonTest, RejectsDeeplyNestedJsonBeforeParsingIt) {
  // 14 MB of '[': rejected before any DOM exists (a DOM of it takes ~1 GB and seconds).
  absl::StatusOr<HdMap> map = ParseHdMapJson(std::string(14'000'000, '['));
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReasonOf(map.status()), ErrorReason::kInvalidMap);
  EXPECT_THAT(map.status().message(),
              HasSubstr("(map json): arrays and objects nest deeper than 64 levels (at byte 64)"));
}

TEST(ParseHdMapJsonTest, AcceptsNestingUpToTheLimitAndIgnoresBracketsInStrings) {
  const auto nested = [](int depth) {  // the root object plus depth - 1 arrays
    return absl::StrCat(R"({"lane_segments": {}, "deep": )", std::string(depth - 1, '['),
                        std::string(depth - 1, ']'), "}");
  };
  EXPECT_TRUE(ParseHdMapJson(nested(64)).ok()) << ParseHdMapJson(nested(64)).status();
  EXPECT_THAT(ParseHdMapJson(nested(65)).status().message(), HasSubstr("deeper than 64"));
  const std::string brackets_in_strings = absl::StrCat(
      R"({"lane_segments": {}, "note": ")", std::string(100, '['), R"(\"\\[[[", "n": 1})");
  EXPECT_TRUE(ParseHdMapJson(brackets_in_strings).ok())
      << ParseHdMapJson(brackets_in_strings).status();
  HdMapOptions options;
  options.max_json_depth = 2;
  EXPECT_FALSE(ParseHdMapJson(nested(3), options).ok());
}

TEST(ParseHdMapJsonTest, RejectsTextOverTheSizeLimitBeforeParsingIt) {
  HdMapOptions options;
  const std::string json = R"({"lane_segments": {}})";
  options.max_json_bytes = json.size();
  EXPECT_TRUE(ParseHdMapJson(json, options).ok());
  options.max_json_bytes = json.size() - 1;
  absl::StatusOr<HdMap> map = ParseHdMapJson(json, options);
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(map.status().message(), HasSubstr("21 bytes exceed the limit of 20 bytes"));
}

TEST(ParseHdMapJsonTest, AcceptsASubnormalCoordinate) {
  // Two distinct points 5e-324 m apart: their squared distance underflows to 0.
  absl::StatusOr<HdMap> map =
      ParseHdMapJson(OneLaneJson(R"([{"x": 0, "y": 2, "z": 0}, {"x": 5e-324, "y": 2, "z": 0}])",
                                 R"([{"x": 0, "y": 0, "z": 0}, {"x": 9, "y": 5e-324, "z": 0}])"));
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->lane_segments[0].left_boundary_city_m[1].x_m, 5e-324);
  for (const Point2& point : map->centerlines[0].points_city_m) {
    EXPECT_TRUE(std::isfinite(point.x_m) && std::isfinite(point.y_m));
  }
  EXPECT_NEAR(map->centerlines[0].points_city_m.back().x_m, 4.5, 1e-12);
}

TEST(ResampleBoundaryTest, GivesFinitePointsForAPieceTooShortToHoldAFractionOfTheLength) {
  // The last piece is 5e-324 m of 10 m: its fraction of the length rounds to 0.
  const std::vector<Point3> boundary = {{10, 0, 0}, {0, 0, 0}, {5e-324, 0, 0}};
  const std::vector<Point3> resampled = ResampleBoundary(boundary, 10);
  ASSERT_EQ(resampled.size(), 10u);
  for (const Point3& point : resampled) EXPECT_TRUE(std::isfinite(point.x_m)) << point.x_m;
  EXPECT_NEAR(resampled.back().x_m, 0.0, 1e-12);
}

TEST(ParseHdMapJsonTest, RejectsACoordinateBeyondTheCityFrameBoundSayingSo) {
  absl::StatusOr<HdMap> map =
      ParseHdMapJson(OneLaneJson(R"([{"x": 0, "y": 2, "z": 0}, {"x": 1e300, "y": 2, "z": 0}])",
                                 R"([{"x": 0, "y": 0, "z": 0}])"));
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(map.status().message(),
              HasSubstr("lane_segments[\"7\"].left_lane_boundary[1].x: 1e+300 m is beyond the "
                        "city frame's bound of |x| <= 1e+06 m"));
}

TEST(ParseHdMapJsonTest, CapsTheInputItEchoesAt512Bytes) {
  // An unterminated 1 MB string: the parser's message quotes the token it read.
  absl::StatusOr<HdMap> map =
      ParseHdMapJson(absl::StrCat(R"({"lane_segments": {"1": ")", std::string(1 << 20, 'a')));
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_LT(map.status().message().size(), 1200u);
  EXPECT_THAT(map.status().message(), HasSubstr("aaa…"));
  // A 1 MB lane key, echoed in the field path.
  map = ParseHdMapJson(
      absl::StrCat(R"({"lane_segments": {")", std::string(1 << 20, 'k'), R"(": {}}})"));
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_LT(map.status().message().size(), 1200u);
  EXPECT_THAT(map.status().message(), HasSubstr("kkk…"));
  // A cut never splits a UTF-8 character: the field is lane_segments["x + 495 'a' + 'é' + ...,
  // so the 512-byte cut falls between the two bytes of 'é' and moves before it.
  map = ParseHdMapJson(absl::StrCat(R"({"lane_segments": {"x)", std::string(495, 'a'), "é",
                                    std::string(100, 'b'), R"(": {}}})"));
  EXPECT_THAT(map.status().message(), HasSubstr("aaa…"));
}

TEST(LoadHdMapFileTest, ReportsAMissingFileAsNotFound) {
  absl::StatusOr<HdMap> map = LoadHdMapFile("/nonexistent/log_map_archive_x.json");
  EXPECT_EQ(map.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(map.status().message(), HasSubstr("/nonexistent/log_map_archive_x.json"));
}

TEST(LoadHdMapFileTest, ReadsEveryLaneOfTheAv2ScenarioMapInIdOrder) {
  if (!fs::exists(Av2MapPath())) GTEST_SKIP() << "shared data missing: " << Av2MapPath();
  absl::StatusOr<HdMap> map = LoadHdMapFile(Av2MapPath());
  ASSERT_TRUE(map.ok()) << map.status();
  ASSERT_EQ(map->lane_segments.size(), 71u);  // the worked example of preprocessing.md 13.1
  for (size_t i = 1; i < map->lane_segments.size(); ++i) {
    EXPECT_LT(map->lane_segments[i - 1].id, map->lane_segments[i].id);
  }
  const auto lane = std::find_if(map->lane_segments.begin(), map->lane_segments.end(),
                                 [](const HdLaneSegment& l) { return l.id == 205119120; });
  ASSERT_NE(lane, map->lane_segments.end());
  EXPECT_EQ(lane->lane_type, LaneType::kBike);
  EXPECT_THAT(lane->predecessors, ElementsAre(205119219));
  EXPECT_THAT(lane->successors, ElementsAre(205119659));
  EXPECT_EQ(lane->left_neighbor_id, 205119290);
  EXPECT_FALSE(lane->right_neighbor_id.has_value());
}

// Every lane segment row of every fixtures/preprocess/<scene>/lanes.csv, taken back to the city
// frame with the fixture's origin and theta, must be the loader's centerline segment.
TEST(LoadHdMapFileTest, CenterlinesMatchTheLanesOfEveryPreprocessFixture) {
  const fs::path root = FixturePath("fixtures/preprocess");
  if (!fs::exists(root)) GTEST_SKIP() << "shared fixtures missing: " << root;
  int scenes = 0;
  for (const fs::directory_entry& dir : fs::directory_iterator(root)) {
    const fs::path meta_path = dir.path() / "meta.json";
    if (!fs::exists(meta_path) || !fs::exists(dir.path() / "lanes.csv")) continue;
    const nlohmann::json meta = nlohmann::json::parse(std::ifstream(meta_path));
    if (meta["source"]["map_source"] != "hd") continue;
    const std::string scene = dir.path().filename().string();
    absl::StatusOr<HdMap> map =
        LoadHdMapFile(FixturePath(meta["source"]["map"].get<std::string>()));
    ASSERT_TRUE(map.ok()) << scene << ": " << map.status();
    const double ox = meta["origin_city"][0], oy = meta["origin_city"][1];
    const double theta = meta["theta"];
    const double c = std::cos(theta), s = std::sin(theta);

    std::ifstream lanes(dir.path() / "lanes.csv");
    std::string line;
    std::getline(lanes, line);  // header
    int rows = 0;
    while (std::getline(lanes, line)) {
      const std::vector<std::string> f = absl::StrSplit(line, ',');
      int64_t id = 0;
      int segment = 0;
      double px, py, vx, vy;
      ASSERT_TRUE(absl::SimpleAtoi(f[1], &id) && absl::SimpleAtoi(f[2], &segment) &&
                  absl::SimpleAtod(f[3], &px) && absl::SimpleAtod(f[4], &py) &&
                  absl::SimpleAtod(f[5], &vx) && absl::SimpleAtod(f[6], &vy))
          << scene << ": " << line;
      const auto lane =
          std::lower_bound(map->centerlines.begin(), map->centerlines.end(), id,
                           [](const LanePolyline& p, int64_t value) { return p.id < value; });
      ASSERT_TRUE(lane != map->centerlines.end() && lane->id == id) << scene << ": lane " << id;
      const Point2& start = lane->points_city_m[segment];
      const Point2& end = lane->points_city_m[segment + 1];
      // 7.1 values in the city frame; the CSV holds 6 decimals of scene-frame values: 1e-4 m
      // (the fixture tolerance) covers the rounding and the frame round trip.
      const double start_x = ox + c * px - s * py, start_y = oy + s * px + c * py;
      const double vec_x = c * vx - s * vy, vec_y = s * vx + c * vy;
      const std::string where = scene + " lane " + std::to_string(id) + " segment " + f[2];
      EXPECT_NEAR(start.x_m, start_x, 1e-4) << where;
      EXPECT_NEAR(start.y_m, start_y, 1e-4) << where;
      EXPECT_NEAR(end.x_m - start.x_m, vec_x, 1e-4) << where;
      EXPECT_NEAR(end.y_m - start.y_m, vec_y, 1e-4) << where;
      EXPECT_EQ(lane->segment_is_intersection[segment], f[7] == "1" ? 1 : 0) << where;
      ++rows;
    }
    EXPECT_GT(rows, 0) << scene;
    ++scenes;
  }
  // The shared set has 16 HD scenes, the bundled part 4.
  EXPECT_GE(scenes, IsBundledFixture("fixtures/preprocess") ? 4 : 15)
      << "expected every HD fixture scene under " << root;
}

}  // namespace
}  // namespace hivt::map
