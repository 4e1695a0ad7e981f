// Tests for map/osm_lanes: spec/osm_map.md sections 3 (runs, duplicates, closed ways), 5 (1.5 m
// resampling, segment indices), 6 (orientation) and 7 (is_intersection), on maps drawn in ASCII.
#include "map/osm_lanes.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geo/city_frame.h"
#include "map/osm_test_support.h"

namespace hivt::map {
namespace {

using testing::AsciiOsmMap;
using testing::AsciiWay;
using ::testing::ElementsAre;

double Distance(const Point2& a, const Point2& b) {
  return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m);
}
Point2 ToPoint2(geo::CityPoint p) { return Point2{p.x_m, p.y_m}; }

// Positions pass through 7-decimal degrees in the file: about 1 cm.
constexpr double kFileRoundingM = 0.02;

class OsmLanesTest : public ::testing::Test {
 protected:
  OsmLanes Load(const AsciiOsmMap& map, const testing::AsciiWriteOptions& options = {}) {
    const std::filesystem::path file = testing::FreshTempDir() / "map.osm";
    map.WriteXml(file, *frame_, options);
    absl::StatusOr<OsmLanes> lanes = LoadOsmLanes(file, *frame_);
    EXPECT_TRUE(lanes.ok()) << lanes.status();
    return lanes.ok() ? *std::move(lanes) : OsmLanes{};
  }

  std::unique_ptr<geo::CityFrame> frame_ = *geo::CityFrame::Create("PIT");
};

// The segment end points a polyline with these vertices and 1.5 m piece counts stands for.
std::vector<Point2> Resample(const std::vector<Point2>& vertices, double spacing_m) {
  LanePolyline line;
  line.points_city_m = vertices;
  line.edge_pieces = PiecesPerEdge(vertices, spacing_m);
  return SegmentPoints(line);
}

TEST(PiecesPerEdgeTest, KeepsEveryVertexAndCutsEachEdgeIntoEqualPieces) {
  const std::vector<Point2> vertices = {{0, 0}, {10, 0}, {10, 1}};
  const std::vector<Point2> points = Resample(vertices, 1.5);
  // 10 m -> ceil(6.67) = 7 pieces of 10/7 m; 1 m stays one piece.
  ASSERT_EQ(points.size(), 7u + 1u + 1u);
  EXPECT_EQ(points[0].x_m, 0.0);
  EXPECT_EQ(points[7].x_m, 10.0);  // the corner is a vertex, exactly
  EXPECT_EQ(points[7].y_m, 0.0);
  EXPECT_EQ(points[8].y_m, 1.0);
  for (size_t k = 0; k < 7; ++k) {
    EXPECT_NEAR(Distance(points[k], points[k + 1]), 10.0 / 7.0, 1e-12) << k;
  }
}

TEST(PiecesPerEdgeTest, DoesNotCutAnEdgeWhoseLengthIsAMultipleUpToRounding) {
  // 8.8 - 1.3 is 7.500000000000001 in doubles: a plain ceil(d / 1.5) would give 6 pieces.
  const std::vector<Point2> noisy = {{1.3, 0}, {8.8, 0}};
  ASSERT_GT(Distance(noisy[0], noisy[1]) / 1.5, 5.0);
  EXPECT_EQ(Resample(noisy, 1.5).size(), 5u + 1u);
  const std::vector<Point2> exact = {{0, 0}, {3, 0}};
  EXPECT_EQ(Resample(exact, 1.5).size(), 2u + 1u);
  const std::vector<Point2> longer = {{0, 0}, {3.0001, 0}};
  EXPECT_EQ(Resample(longer, 1.5).size(), 3u + 1u);
}

TEST(PiecesPerEdgeTest, LeavesShortEdgesAndSinglePointsAlone) {
  const std::vector<Point2> short_edges = {{0, 0}, {0.4, 0.3}, {1.0, 0.3}};
  const std::vector<Point2> points = Resample(short_edges, 1.5);
  ASSERT_EQ(points.size(), 3u);
  EXPECT_EQ(points[1].x_m, 0.4);
  EXPECT_EQ(Resample(std::vector<Point2>{{5, 5}}, 1.5).size(), 1u);
  EXPECT_TRUE(Resample({}, 1.5).empty());
  EXPECT_TRUE(PiecesPerEdge(std::vector<Point2>{{5, 5}}, 1.5).empty());
}

TEST_F(OsmLanesTest, EmitsOnePolylinePerRoadWayWithSpacingAtMostOnePointFiveMetres) {
  //   A------B
  //          |
  //          C
  AsciiOsmMap map(R"(
A------B
       |
       C
)",
                  5.0);
  map.AddWay(AsciiWay{42, "ABC", {{"highway", "residential"}}});
  const OsmLanes lanes = Load(map);
  ASSERT_EQ(lanes.polylines.size(), 1u);
  const LanePolyline& line = lanes.polylines[0];
  EXPECT_EQ(line.id, 42);
  EXPECT_EQ(line.first_segment_index, 0);
  EXPECT_FALSE(line.oneway);
  // A-B is 35 m -> 24 pieces; B-C is 10 m -> 7 pieces. (Exact multiples of 1.5 m would make
  // the counts hostage to the file's 1 cm rounding.)
  // Only the vertices are stored; the pieces are interpolated on reading.
  EXPECT_EQ(line.points_city_m.size(), 3u);
  EXPECT_THAT(line.edge_pieces, ::testing::ElementsAre(24u, 7u));
  const std::vector<Point2> points = SegmentPoints(line);
  ASSERT_EQ(points.size(), 24u + 7u + 1u);
  EXPECT_EQ(line.segment_is_intersection.size(), points.size() - 1);
  EXPECT_LT(Distance(points[0], ToPoint2(map.Position('A'))), kFileRoundingM);
  EXPECT_LT(Distance(points[24], ToPoint2(map.Position('B'))), kFileRoundingM);
  EXPECT_LT(Distance(points.back(), ToPoint2(map.Position('C'))), kFileRoundingM);
  for (size_t k = 0; k + 1 < points.size(); ++k) {
    EXPECT_LE(Distance(points[k], points[k + 1]), 1.5) << k;
  }
  EXPECT_EQ(lanes.report.num_polylines, 1);
  EXPECT_EQ(lanes.report.num_segments, 31);
  EXPECT_EQ(lanes.report.num_points, 32);
  EXPECT_GT(lanes.report.resident_bytes, 3 * static_cast<int64_t>(sizeof(Point2)));
}

TEST_F(OsmLanesTest, SplitsAtMissingNodesAndKeepsCountingSegmentsAcrossTheGap) {
  //   A---B---C---D---E---F      C is not in the file
  AsciiOsmMap map("A---B---C---D---E---F", 2.5);
  map.AddWay(AsciiWay{7, "ABCDEF", {{"highway", "primary"}, {"oneway", "yes"}}});
  testing::AsciiWriteOptions options;
  options.omit_nodes = "C";
  const OsmLanes lanes = Load(map, options);
  ASSERT_EQ(lanes.polylines.size(), 2u);
  // Edges are 10 m: 7 pieces each. Run A-B: segments 0..6; run D-E-F: 7..20.
  EXPECT_EQ(lanes.polylines[0].id, 7);
  EXPECT_EQ(lanes.polylines[0].first_segment_index, 0);
  EXPECT_EQ(lanes.polylines[0].NumSegments(), 7u);
  EXPECT_EQ(lanes.polylines[1].id, 7);
  EXPECT_EQ(lanes.polylines[1].first_segment_index, 7);
  EXPECT_EQ(lanes.polylines[1].NumSegments(), 14u);
  EXPECT_TRUE(lanes.polylines[1].oneway);
  // Runs are never bridged: the second starts at D, not at B.
  EXPECT_LT(Distance(lanes.polylines[1].points_city_m[0], ToPoint2(map.Position('D'))),
            kFileRoundingM);
  EXPECT_EQ(lanes.report.num_missing_node_refs, 1);
}

TEST_F(OsmLanesTest, RunsWithFewerThanTwoDistinctPositionsYieldNothing) {
  //   A---B---C---D---E      B and D missing: A, C and E stand alone
  AsciiOsmMap map("A---B---C---D---E", 2.5);
  map.AddWay(AsciiWay{1, "ABCDE", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{2, "AA", {{"highway", "residential"}}});  // one node, referenced twice
  testing::AsciiWriteOptions options;
  options.omit_nodes = "BD";
  const OsmLanes lanes = Load(map, options);
  EXPECT_TRUE(lanes.polylines.empty());
  EXPECT_EQ(lanes.report.num_segments, 0);
}

TEST_F(OsmLanesTest, CollapsesRepeatedReferencesAndDuplicatedCoordinates) {
  //   A---B      X is a second node exactly on top of B
  AsciiOsmMap map("A---B", 2.5);
  map.AddNode('X', map.Position('B'));
  map.AddWay(AsciiWay{1, "AABXB", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{2, "AB", {{"highway", "residential"}}});
  const OsmLanes lanes = Load(map);
  ASSERT_EQ(lanes.polylines.size(), 2u);
  EXPECT_EQ(lanes.polylines[0].points_city_m.size(), 2u);
  EXPECT_EQ(lanes.polylines[0].points_city_m.size(), lanes.polylines[1].points_city_m.size());
  EXPECT_EQ(lanes.polylines[0].points_city_m.back().x_m,
            lanes.polylines[1].points_city_m.back().x_m);
}

TEST_F(OsmLanesTest, ReversesOnewayMinusOneAndEmitsTwoWayRoadsOnce) {
  //   A---B---C
  AsciiOsmMap map("A---B---C", 2.5);
  map.AddWay(AsciiWay{1, "ABC", {{"highway", "residential"}, {"oneway", "-1"}}});
  map.AddWay(AsciiWay{2, "ABC", {{"highway", "residential"}}});
  const OsmLanes lanes = Load(map);
  ASSERT_EQ(lanes.polylines.size(), 2u);  // no reversed copy of the two-way road
  const LanePolyline& reversed = lanes.polylines[0];
  const LanePolyline& two_way = lanes.polylines[1];
  EXPECT_TRUE(reversed.oneway);
  EXPECT_FALSE(two_way.oneway);
  EXPECT_LT(Distance(reversed.points_city_m.front(), ToPoint2(map.Position('C'))), kFileRoundingM);
  EXPECT_LT(Distance(reversed.points_city_m.back(), ToPoint2(map.Position('A'))), kFileRoundingM);
  EXPECT_LT(Distance(two_way.points_city_m.front(), ToPoint2(map.Position('A'))), kFileRoundingM);
  // Segment 0 of the reversed way starts at C and points west, along the traffic.
  const std::vector<Point2> reversed_points = SegmentPoints(reversed);
  EXPECT_LT(reversed_points[1].x_m, reversed_points[0].x_m);
}

TEST_F(OsmLanesTest, ClosedWaysStayClosed) {
  //   A---B
  //   |   |
  //   D---C
  AsciiOsmMap map(R"(
A---B
|   |
D---C
)",
                  5.0);
  map.AddWay(AsciiWay{1, "ABCDA", {{"highway", "primary"}, {"junction", "roundabout"}}});
  const OsmLanes lanes = Load(map);
  ASSERT_EQ(lanes.polylines.size(), 1u);
  const LanePolyline& ring = lanes.polylines[0];
  EXPECT_TRUE(ring.oneway);
  EXPECT_EQ(ring.points_city_m.front().x_m, ring.points_city_m.back().x_m);
  EXPECT_EQ(ring.points_city_m.front().y_m, ring.points_city_m.back().y_m);
}

TEST_F(OsmLanesTest, FlagsSegmentsWhoseStartIsWithinTenMetresOfAMarker) {
  //   A-----------------------------B        (60 m)
  //                  S                        a stop sign 5 m south of the road, on no way
  AsciiOsmMap map(R"(
A-----------------------------B
              S
)",
                  2.0);
  map.AddWay(AsciiWay{1, "AB", {{"highway", "residential"}}});
  map.TagNode('S', {{"highway", "stop"}});
  const OsmLanes lanes = Load(map);
  ASSERT_EQ(lanes.markers.size(), 1u);
  EXPECT_EQ(lanes.markers[0].node_id, AsciiOsmMap::NodeId('S'));
  ASSERT_EQ(lanes.polylines.size(), 1u);
  const LanePolyline& line = lanes.polylines[0];
  const std::vector<Point2> points = SegmentPoints(line);
  int flagged = 0;
  for (size_t k = 0; k < line.segment_is_intersection.size(); ++k) {
    const double d = Distance(points[k], lanes.markers[0].position_city_m);
    if (std::abs(d - 10.0) < kFileRoundingM) continue;  // too close to the edge to judge here
    EXPECT_EQ(line.segment_is_intersection[k], d <= 10.0 ? 1 : 0) << "segment " << k << " at " << d;
    flagged += line.segment_is_intersection[k];
  }
  // |x - 28| <= sqrt(100 - 16) = 9.17 m: about 18.3 m of road, spaced 60/40 = 1.5 m.
  EXPECT_GE(flagged, 11);
  EXPECT_LE(flagged, 13);
  EXPECT_EQ(lanes.report.num_intersection_segments, flagged);
}

TEST_F(OsmLanesTest, FlagsComeFromTheStartPointOfEachSegment) {
  //   A---------------------B      a light on B, the way's last node
  AsciiOsmMap map("A---------------------B", 1.6);  // 35.2 m: 24 pieces of 1.467 m
  map.AddWay(AsciiWay{1, "AB", {{"highway", "residential"}}});
  map.AddWay(AsciiWay{2, "AB", {{"highway", "residential"}, {"oneway", "-1"}}});
  map.TagNode('B', {{"highway", "traffic_signals"}});
  const OsmLanes lanes = Load(map);
  ASSERT_EQ(lanes.polylines.size(), 2u);
  // Along A->B the point at B ends the polyline, so it starts no segment; the 6 segments that
  // start 1.47 ... 8.8 m before B are flagged.
  const std::vector<uint8_t>& forward = lanes.polylines[0].segment_is_intersection;
  ASSERT_EQ(forward.size(), 24u);
  EXPECT_EQ(forward.back(), 1);
  EXPECT_EQ(forward.front(), 0);
  EXPECT_EQ(std::count(forward.begin(), forward.end(), 1), 6);
  // Reversed, B starts the polyline: segment 0 and the 6 after it are flagged.
  const std::vector<uint8_t>& backward = lanes.polylines[1].segment_is_intersection;
  EXPECT_EQ(backward.front(), 1);
  EXPECT_EQ(backward.back(), 0);
  EXPECT_EQ(std::count(backward.begin(), backward.end(), 1), 7);
}

TEST_F(OsmLanesTest, MapWithoutMarkersHasNoIntersections) {
  AsciiOsmMap map("A---B---C", 5.0);
  map.AddWay(AsciiWay{1, "ABC", {{"highway", "road"}}});
  map.TagNode('B', {{"highway", "give_way"}});
  const OsmLanes lanes = Load(map);
  ASSERT_EQ(lanes.polylines.size(), 1u);
  EXPECT_TRUE(lanes.markers.empty());
  EXPECT_THAT(lanes.polylines[0].segment_is_intersection, ::testing::Each(0));
}

TEST_F(OsmLanesTest, RejectsInvalidOptions) {
  OsmLaneOptions options;
  options.spacing_m = 0.0;
  EXPECT_EQ(BuildOsmLanes(OsmRoadNetwork{}, *frame_, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  options = OsmLaneOptions{};
  options.marker_radius_m = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(options.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(OsmLanesTest, NodesProjCannotPlaceInTheFrameAreAnError) {
  OsmRoadNetwork network;
  network.report.file = "far_away.osm";
  network.ways.push_back(OsmRoadWay{1, OsmDirection::kTwoWay, 0, 2});
  network.way_nodes.push_back(OsmWayNode{-80.0, 40.4});
  network.way_nodes.push_back(OsmWayNode{-80.0, 95.0});  // beyond the pole
  absl::StatusOr<OsmLanes> lanes = BuildOsmLanes(network, *frame_);
  EXPECT_EQ(lanes.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(lanes.status().message()), ::testing::HasSubstr("far_away.osm"));
}

}  // namespace
}  // namespace hivt::map
