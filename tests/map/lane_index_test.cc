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
#include "common/paths.h"
#include "map/hd_map_loader.h"

namespace hivt::map {
namespace {

using ::testing::ElementsAre;

LanePolyline Polyline(int64_t id, std::vector<Point2> points, int first_segment_index = 0) {
  LanePolyline polyline;
  polyline.id = id;
  polyline.segment_is_intersection.assign(points.size() - 1, 0);
  polyline.points_city_m = std::move(points);
  polyline.first_segment_index = first_segment_index;
  return polyline;
}

TEST(LaneIndexTest, OrdersSegmentsByPolylineIdThenSegmentIndex) {
  const std::vector<LanePolyline> polylines = {
      Polyline(30, {{0, 0}, {1, 0}, {2, 0}}), Polyline(10, {{0, 1}, {1, 1}}),
      Polyline(30, {{5, 0}, {6, 0}}, /*first_segment_index=*/4),  // an OSM run after a gap
  };
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(polylines);
  ASSERT_TRUE(index.ok()) << index.status();
  std::vector<std::pair<int64_t, int>> order;
  for (const LaneSegment& s : index->segments()) order.emplace_back(s.polyline_id, s.segment_index);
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

TEST(LaneIndexTest, RejectsANonPositiveCellSize) {
  EXPECT_EQ(LaneIndex::Build({}, LaneIndexOptions{0.0}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

// The grid is only an accelerator: for any cell size it must return exactly the brute-force set.
TEST(LaneIndexTest, AgreesWithABruteForceScanOnARealMap) {
  const std::filesystem::path path = SharedPath(
      "data/av2_sensor/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000/"
      "log_map_archive_3bffdcff-c3a7-38b6-a0f2-64196d130958____PIT_city_71109.json");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data missing: " << path;
  absl::StatusOr<HdMap> map = LoadHdMapFile(path);
  ASSERT_TRUE(map.ok()) << map.status();
  const absl::Span<const LaneSegment> segments = map->index.segments();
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
      std::vector<int32_t> expected;
      for (size_t i = 0; i < segments.size(); ++i) {
        for (const Point2& p : points) {
          const double dx = segments[i].start_city_m.x_m - p.x_m;
          const double dy = segments[i].start_city_m.y_m - p.y_m;
          if (std::sqrt(dx * dx + dy * dy) < radius_m) {
            expected.push_back(static_cast<int32_t>(i));
            break;
          }
        }
      }
      EXPECT_EQ(index->SegmentsNear(points, radius_m), expected)
          << "cell " << cell_size_m << " trial " << trial;
    }
  }
}

}  // namespace
}  // namespace hivt::map
