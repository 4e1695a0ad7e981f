// The road graphs: an HD map's lanes with resolved successors and same-direction neighbours, an
// OSM region's ways cut at shared nodes into one lane per direction that continue at junctions.
#include "traffic/road_graph.h"

#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "common/paths.h"
#include "map/hd_map_loader.h"
#include "map/osm_region.h"
#include "map/region_cache.h"
#include "scene/scene_dir.h"

namespace hivt::traffic {
namespace {

const std::filesystem::path kPittsburghScene =
    SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";
const std::filesystem::path kPittsburghOsm = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";

double Heading(const map::Point2& from, const map::Point2& to) {
  return std::atan2(to.y_m - from.y_m, to.x_m - from.x_m);
}
double EndHeading(const RoadLane& lane) {
  const auto& p = lane.points_city_m;
  return Heading(p[p.size() - 2], p.back());
}
double StartHeading(const RoadLane& lane) {
  return Heading(lane.points_city_m[0], lane.points_city_m[1]);
}

RoadGraph HdGraph() {
  absl::StatusOr<std::filesystem::path> file = scene::FindHdMapFile(kPittsburghScene);
  EXPECT_TRUE(file.ok()) << file.status();
  absl::StatusOr<map::HdMap> map = map::LoadHdMapFile(*file);
  EXPECT_TRUE(map.ok()) << map.status();
  return RoadGraphFromHdMap(*map);
}

TEST(RoadGraphTest, HdLanesKeepTheirTopologyAndGeometry) {
  const RoadGraph graph = HdGraph();
  ASSERT_GT(graph.lanes.size(), 100u);
  int with_successors = 0, with_neighbors = 0, with_stop_lines = 0;
  for (const RoadLane& lane : graph.lanes) {
    ASSERT_GE(lane.points_city_m.size(), 2u);
    ASSERT_EQ(lane.arc_m.size(), lane.points_city_m.size());
    for (size_t k = 1; k < lane.arc_m.size(); ++k) EXPECT_GT(lane.arc_m[k], lane.arc_m[k - 1]);
    EXPECT_GE(lane.width_m, 2.0);
    EXPECT_LE(lane.width_m, 6.0);
    with_successors += !lane.successors.empty();
    for (int next : lane.successors) {
      // A successor starts where its lane ends.
      const RoadLane& successor = graph.lanes[static_cast<size_t>(next)];
      EXPECT_LT(std::hypot(successor.points_city_m[0].x_m - lane.points_city_m.back().x_m,
                           successor.points_city_m[0].y_m - lane.points_city_m.back().y_m),
                1.0);
    }
    for (int neighbor : {lane.left_neighbor, lane.right_neighbor}) {
      if (neighbor < 0) continue;
      ++with_neighbors;
      EXPECT_GT(
          std::cos(StartHeading(graph.lanes[static_cast<size_t>(neighbor)]) - StartHeading(lane)),
          0.0);
    }
    if (lane.stop_line_arc_m) {
      ++with_stop_lines;
      EXPECT_FALSE(lane.is_intersection);
      EXPECT_DOUBLE_EQ(*lane.stop_line_arc_m, lane.length_m());
    }
  }
  EXPECT_GT(with_successors, static_cast<int>(graph.lanes.size()) / 2);
  EXPECT_GT(with_neighbors, 10);
  EXPECT_GT(with_stop_lines, 5);
}

TEST(RoadGraphTest, PoseAlongFollowsTheLaneAndContinuesStraightPastItsEnds) {
  RoadLane lane;
  lane.points_city_m = {{0.0, 0.0}, {10.0, 0.0}, {10.0, 10.0}};
  lane.arc_m = {0.0, 10.0, 20.0};
  LanePose pose = PoseAlong(lane, 5.0, 1.0);
  EXPECT_NEAR(pose.position_city_m.x_m, 5.0, 1e-12);
  EXPECT_NEAR(pose.position_city_m.y_m, 1.0, 1e-12);  // left of +x is +y
  pose = PoseAlong(lane, 25.0, -2.0);
  EXPECT_NEAR(pose.position_city_m.x_m, 12.0, 1e-12);  // right of +y is +x
  EXPECT_NEAR(pose.position_city_m.y_m, 15.0, 1e-12);
  EXPECT_NEAR(pose.heading_rad, M_PI / 2, 1e-12);
  pose = PoseAlong(lane, -3.0, 0.0);
  EXPECT_NEAR(pose.position_city_m.x_m, -3.0, 1e-12);

  const LaneProjection onto = ProjectOnto(lane, {4.0, -1.5});
  EXPECT_NEAR(onto.arc_m, 4.0, 1e-12);
  EXPECT_NEAR(onto.left_m, -1.5, 1e-12);
  EXPECT_NEAR(onto.distance_m, 1.5, 1e-12);
}

TEST(RoadGraphTest, OsmWaysBecomeOneConnectedLanePerDirection) {
  absl::StatusOr<map::OsmLanes> osm =
      map::LoadOsmLanesInCity(kPittsburghOsm, "PIT", map::RegionCacheOptions().region.lanes);
  ASSERT_TRUE(osm.ok()) << osm.status();
  const RoadGraph graph = RoadGraphFromOsm(*osm);
  ASSERT_GT(graph.lanes.size(), osm->polylines.size());  // cut at junctions, two-way split

  int two_way_pairs = 0, with_successors = 0, with_stop_lines = 0;
  for (size_t a = 0; a < graph.lanes.size(); ++a) {
    const RoadLane& lane = graph.lanes[a];
    with_successors += !lane.successors.empty();
    with_stop_lines += lane.stop_line_arc_m.has_value();
    for (int next : lane.successors) {
      // Never straight back into the opposite lane of the same piece.
      const RoadLane& successor = graph.lanes[static_cast<size_t>(next)];
      const bool reverse_twin = successor.source_id == lane.source_id &&
                                std::cos(StartHeading(successor) - EndHeading(lane)) < -0.99;
      EXPECT_FALSE(reverse_twin) << "lane " << a << " continues into its own reverse";
    }
    if (a + 1 < graph.lanes.size() && graph.lanes[a + 1].source_id == lane.source_id) {
      const RoadLane& other = graph.lanes[a + 1];
      if (std::cos(StartHeading(other) - EndHeading(lane)) < -0.99) {
        // The two directions of a two-way road: 3.5 m apart, each on its right-hand side.
        ++two_way_pairs;
        const LaneProjection onto = ProjectOnto(other, lane.points_city_m[1]);
        EXPECT_NEAR(onto.left_m, 3.5, 0.2);
      }
    }
  }
  EXPECT_GT(two_way_pairs, 20);
  EXPECT_GT(with_successors, static_cast<int>(graph.lanes.size()) * 3 / 4);
  EXPECT_GT(with_stop_lines, 0);  // the region's traffic signals
}

}  // namespace
}  // namespace hivt::traffic
