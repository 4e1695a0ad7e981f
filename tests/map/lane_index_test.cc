// Tests for map/lane_index: segment order, the strict radius rule, and agreement with a brute-force
// scan on a real map.
#include "map/lane_index.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/error_reason.h"
#include "map/hd_map_loader.h"
#include "support/fixture_paths.h"

namespace hivt::map {
namespace {

using ::hivt::testing::FixturePath;
using ::testing::ElementsAre;

LanePolyline Polyline(int64_t id, std::vector<Point2> points, int first_segment_index = 0) {
  LanePolyline polyline;
  polyline.id = id;
  polyline.segment_is_intersection.assign(points.size() - 1, 0);
  polyline.points_city_m = std::move(points);
  polyline.first_segment_index = first_segment_index;
  return polyline;
}

// The brute-force answer SegmentsNear must give: every segment start strictly within the radius.
std::vector<int32_t> ScanNear(const std::vector<LaneSegment>& segments,
                              const std::vector<Point2>& points, double radius_m) {
  std::vector<int32_t> near;
  for (size_t i = 0; i < segments.size(); ++i) {
    for (const Point2& p : points) {
      const double dx = segments[i].start_city_m.x_m - p.x_m;
      const double dy = segments[i].start_city_m.y_m - p.y_m;
      if (std::sqrt(dx * dx + dy * dy) < radius_m) {
        near.push_back(static_cast<int32_t>(i));
        break;
      }
    }
  }
  return near;
}

TEST(LaneIndexTest, OrdersSegmentsByPolylineIdThenSegmentIndex) {
  const std::vector<LanePolyline> polylines = {
      Polyline(30, {{0, 0}, {1, 0}, {2, 0}}), Polyline(10, {{0, 1}, {1, 1}}),
      Polyline(30, {{5, 0}, {6, 0}}, /*first_segment_index=*/4),  // an OSM run after a gap
  };
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(polylines);
  ASSERT_TRUE(index.ok()) << index.status();
  std::vector<std::pair<int64_t, int>> order;
  for (const LaneSegment& s : index->AllSegments()) {
    order.emplace_back(s.polyline_id, s.segment_index);
  }
  EXPECT_THAT(order, ElementsAre(std::pair<int64_t, int>{10, 0}, std::pair<int64_t, int>{30, 0},
                                 std::pair<int64_t, int>{30, 1}, std::pair<int64_t, int>{30, 4}));
  EXPECT_THAT(index->SegmentsNear(std::vector<Point2>{{3, 0}}, 100.0), ElementsAre(0, 1, 2, 3));
}

TEST(LaneIndexTest, ExcludesAStartPointExactlyAtTheRadius) {
  // preprocessing.md 7.4: strictly less than the radius. 3-4-5 keeps the distance exact.
  const std::vector<LanePolyline> polylines = {Polyline(1, {{3, 4}, {3, 5}})};
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(polylines);
  ASSERT_TRUE(index.ok()) << index.status();
  EXPECT_TRUE(index->SegmentsNear(std::vector<Point2>{{0, 0}}, 5.0).empty());
  EXPECT_THAT(index->SegmentsNear(std::vector<Point2>{{0, 0}}, std::nextafter(5.0, 6.0)),
              ElementsAre(0));
}

TEST(LaneIndexTest, ReturnsTheUnionOverQueryPointsOnce) {
  const std::vector<LanePolyline> polylines = {
      Polyline(1, {{0, 0}, {10, 0}, {20, 0}, {30, 0}, {40, 0}})};
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(polylines, LaneIndexOptions{5.0});
  ASSERT_TRUE(index.ok()) << index.status();
  EXPECT_THAT(index->SegmentsNear(std::vector<Point2>{{31, 0}, {1, 0}, {2, 0}}, 12.0),
              ElementsAre(0, 1, 2, 3));
}

TEST(LaneIndexTest, FindsNothingInAnEmptyIndex) {
  EXPECT_TRUE(LaneIndex().SegmentsNear(std::vector<Point2>{{0, 0}}, 1e9).empty());
}

TEST(LaneIndexTest, RejectsAPolylineWhoseFlagsDoNotMatchItsSegments) {
  LanePolyline polyline = Polyline(1, {{0, 0}, {1, 0}});
  polyline.segment_is_intersection.push_back(1);
  EXPECT_EQ(LaneIndex::Build({polyline}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(LaneIndexTest, RejectsTheSameSegmentTwice) {
  const std::vector<LanePolyline> polylines = {Polyline(1, {{0, 0}, {1, 0}}),
                                               Polyline(1, {{5, 0}, {6, 0}})};
  EXPECT_EQ(LaneIndex::Build(polylines).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(LaneIndexTest, RejectsPieceCountsThatDoNotMatchTheEdges) {
  LanePolyline polyline = Polyline(1, {{0, 0}, {1, 0}, {2, 0}});
  polyline.edge_pieces = {3};  // two edges
  EXPECT_EQ(LaneIndex::Build({polyline}).status().code(), absl::StatusCode::kInvalidArgument);
  polyline.edge_pieces = {1, 0};
  EXPECT_EQ(LaneIndex::Build({polyline}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(LaneIndexTest, RejectsOverlappingRunsOfOneWay) {
  // Run 0 covers segments 0..2 of way 1, the second run claims segment 2 again.
  LanePolyline first = Polyline(1, {{0, 0}, {3, 0}});
  first.edge_pieces = {3};
  first.segment_is_intersection.assign(3, 0);
  const std::vector<LanePolyline> polylines = {first, Polyline(1, {{9, 0}, {10, 0}}, 2)};
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(polylines);
  ASSERT_EQ(index.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(index.status().message(), ::testing::HasSubstr("segment 2 appears twice"));
}

TEST(LaneIndexTest, InterpolatesThePiecesOfEachEdgeWithTheirOwnFlags) {
  LanePolyline polyline = Polyline(5, {{0, 0}, {4, 0}, {4, 1}}, /*first_segment_index=*/10);
  polyline.edge_pieces = {4, 1};
  polyline.segment_is_intersection = {0, 1, 0, 0, 1};
  absl::StatusOr<LaneIndex> index = LaneIndex::Build({polyline});
  ASSERT_TRUE(index.ok()) << index.status();
  ASSERT_EQ(index->num_segments(), 5);
  const std::vector<LaneSegment> segments = index->AllSegments();
  const std::vector<Point2> points = SegmentPoints(polyline);
  ASSERT_EQ(points.size(), 6u);
  for (size_t k = 0; k < segments.size(); ++k) {
    EXPECT_EQ(segments[k].polyline_id, 5);
    EXPECT_EQ(segments[k].segment_index, 10 + static_cast<int>(k));
    EXPECT_EQ(segments[k].start_city_m.x_m, points[k].x_m) << k;  // bit for bit
    EXPECT_EQ(segments[k].start_city_m.y_m, points[k].y_m) << k;
    EXPECT_EQ(segments[k].end_city_m.x_m, points[k + 1].x_m) << k;
    EXPECT_EQ(segments[k].end_city_m.y_m, points[k + 1].y_m) << k;
    EXPECT_EQ(segments[k].is_intersection, polyline.segment_is_intersection[k]) << k;
  }
  EXPECT_EQ(segments[1].start_city_m.x_m, 1.0);
  EXPECT_EQ(segments[3].end_city_m.x_m, 4.0);  // the vertex, exactly
  // Reading a subset gives the same segments as reading all.
  const std::vector<LaneSegment> some = index->Segments(std::vector<int32_t>{1, 4});
  ASSERT_EQ(some.size(), 2u);
  EXPECT_EQ(some[0].segment_index, 11);
  EXPECT_EQ(some[1].segment_index, 14);
  EXPECT_EQ(some[1].is_intersection, 1);
}

// Long edges cut into many pieces: the index narrows the pieces it tests per edge, and must still
// return exactly what a scan of every interpolated start finds.
TEST(LaneIndexTest, AgreesWithABruteForceScanOverLongCutEdges) {
  std::mt19937 random(11);
  std::uniform_real_distribution<double> coordinate(0.0, 2000.0);
  std::vector<LanePolyline> polylines;
  for (int64_t id = 0; id < 40; ++id) {
    std::vector<Point2> vertices;
    for (int v = 0; v < 2 + id % 4; ++v)
      vertices.push_back({coordinate(random), coordinate(random)});
    LanePolyline line = Polyline(id, vertices);
    line.edge_pieces.clear();
    size_t segments = 0;
    for (size_t e = 0; e + 1 < vertices.size(); ++e) {
      const double length =
          std::hypot(vertices[e + 1].x_m - vertices[e].x_m, vertices[e + 1].y_m - vertices[e].y_m);
      line.edge_pieces.push_back(static_cast<uint32_t>(std::ceil(length / 1.5)));
      segments += line.edge_pieces.back();
    }
    line.segment_is_intersection.assign(segments, 0);
    polylines.push_back(std::move(line));
  }
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(polylines);
  ASSERT_TRUE(index.ok()) << index.status();
  const std::vector<LaneSegment> segments = index->AllSegments();
  size_t total_found = 0;
  for (int trial = 0; trial < 30; ++trial) {
    std::vector<Point2> points;
    for (int p = 0; p < 1 + trial % 4; ++p)
      points.push_back({coordinate(random), coordinate(random)});
    const double radius_m = 20.0 + 15.0 * (trial % 8);
    const std::vector<int32_t> expected = ScanNear(segments, points, radius_m);
    EXPECT_EQ(index->SegmentsNear(points, radius_m), expected) << "trial " << trial;
    total_found += expected.size();
  }
  EXPECT_GT(total_found, 500u);  // the trials did reach the roads
}

// Found by fuzz/hd_map_json_fuzzer: finite coordinates far beyond any map overflowed the grid.
TEST(LaneIndexTest, RejectsLanesSpanningMoreThanAnyMapCould) {
  const std::vector<LanePolyline> polylines = {Polyline(1, {{0, 0}, {1, 0}}),
                                               Polyline(2, {{2e89, 0}, {2e89 + 1e80, 0}})};
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(polylines);
  ASSERT_EQ(index.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(index.status().message(), ::testing::HasSubstr("more than any map can"));
}

TEST(LaneIndexTest, RejectsANonPositiveCellSize) {
  EXPECT_EQ(LaneIndex::Build({}, LaneIndexOptions{0.0}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// The grid is only an accelerator: for any cell size it must return exactly the brute-force set.
TEST(LaneIndexTest, AgreesWithABruteForceScanOnARealMap) {
  const std::filesystem::path path = FixturePath(
      "data/av2_sensor/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000/"
      "log_map_archive_3bffdcff-c3a7-38b6-a0f2-64196d130958____PIT_city_71109.json");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data missing: " << path;
  absl::StatusOr<HdMap> map = LoadHdMapFile(path);
  ASSERT_TRUE(map.ok()) << map.status();
  const std::vector<LaneSegment> segments = map->index.AllSegments();
  ASSERT_FALSE(segments.empty());
  std::mt19937 random(7);
  std::uniform_int_distribution<size_t> pick(0, segments.size() - 1);
  std::uniform_real_distribution<double> jitter(-80.0, 80.0);
  for (double cell_size_m : {3.0, 50.0, 1000.0}) {
    absl::StatusOr<LaneIndex> index =
        LaneIndex::Build(map->centerlines, LaneIndexOptions{cell_size_m});
    ASSERT_TRUE(index.ok()) << index.status();
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<Point2> points;
      for (int p = 0; p < 1 + trial % 5; ++p) {
        const Point2& near = segments[pick(random)].start_city_m;
        points.push_back({near.x_m + jitter(random), near.y_m + jitter(random)});
      }
      const double radius_m = 10.0 + 10.0 * (trial % 12);
      const std::vector<int32_t> expected = ScanNear(segments, points, radius_m);
      EXPECT_EQ(index->SegmentsNear(points, radius_m), expected)
          << "cell " << cell_size_m << " trial " << trial;
    }
  }
}

}  // namespace
}  // namespace hivt::map
