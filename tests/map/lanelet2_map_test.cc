// Tests for map/lanelet2_map: the bundled Lanelet2 maps (Karlsruhe, Autoware's Kashiwa test map)
// read into lanes as the HD path builds them, their frames, intersections, and the errors a
// malformed file gets.
#include "map/lanelet2_map.h"

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_join.h>
#include <absl/strings/str_replace.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "geo/city_frame.h"
#include "geo/mgrs.h"
#include "geo/utm_frame.h"

namespace hivt::map {
namespace {

using ::testing::HasSubstr;

const std::filesystem::path kKarlsruhe =
    SourceDir() / "data/lanelet2/karlsruhe_mapping_example.osm";
const std::filesystem::path kKashiwa = SourceDir() / "data/lanelet2/autoware_test_map.osm";

std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

geo::CityFrameParams KashiwaGrid() { return *geo::MgrsFrame("54SVE"); }

geo::CityFrameParams KarlsruheFrame() {
  return *geo::FrameAroundPoint(geo::LonLat{8.424, 49.005}, "karlsruhe");
}

const LaneletInfo* FindLanelet(const Lanelet2Map& map, int64_t id) {
  for (const LaneletInfo& info : map.lanelets) {
    if (info.id == id) return &info;
  }
  return nullptr;
}

const HdLaneSegment* FindLane(const Lanelet2Map& map, int64_t id) {
  for (const HdLaneSegment& lane : map.lanes.lane_segments) {
    if (lane.id == id) return &lane;
  }
  return nullptr;
}

std::vector<const LanePolyline*> PiecesOf(const Lanelet2Map& map, int64_t id) {
  std::vector<const LanePolyline*> pieces;
  for (const LanePolyline& piece : map.lanes.centerlines) {
    if (piece.id == id) pieces.push_back(&piece);
  }
  return pieces;
}

// A small Lanelet2 file: nodes (id, lat, lon), ways (id, node ids), lanelets (id, left, right,
// extra tags), written as an editor would.
struct TinyMap {
  struct Node {
    int64_t id;
    double lat;
    double lon;
  };
  std::vector<Node> nodes;
  std::vector<std::pair<int64_t, std::vector<int64_t>>> ways;
  std::vector<std::string> relations;  // raw XML

  std::string Xml() const {
    std::string xml = "<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6'>\n";
    for (const Node& node : nodes) {
      absl::StrAppend(&xml, "  <node id='", node.id, "' lat='", absl::StrFormat("%.10f", node.lat),
                      "' lon='", absl::StrFormat("%.10f", node.lon), "'/>\n");
    }
    for (const auto& [id, refs] : ways) {
      absl::StrAppend(&xml, "  <way id='", id, "'>\n");
      for (const int64_t ref : refs) absl::StrAppend(&xml, "    <nd ref='", ref, "'/>\n");
      absl::StrAppend(&xml, "    <tag k='type' v='line_thin'/>\n  </way>\n");
    }
    for (const std::string& relation : relations) absl::StrAppend(&xml, relation);
    absl::StrAppend(&xml, "</osm>\n");
    return xml;
  }
};

std::string Lanelet(int64_t id, int64_t left, int64_t right, const std::string& tags = "") {
  return absl::StrCat("  <relation id='", id, "'>\n    <member type='way' ref='", left,
                      "' role='left'/>\n    <member type='way' ref='", right,
                      "' role='right'/>\n    <tag k='type' v='lanelet'/>\n", tags,
                      "  </relation>\n");
}

// A straight road heading east from (lat, lon0) for `length_m`, 3.5 m wide: left bound way 1
// (nodes 1-2), right bound way 2 (nodes 3-4).
TinyMap StraightRoad(double length_m, bool right_digitised_backwards = false) {
  constexpr double kLat = 49.0;
  constexpr double kLon = 8.4;
  const double metres_per_degree_lon = 111'320.0 * std::cos(kLat * M_PI / 180.0);
  const double half_width_deg = 1.75 / 111'132.0;
  const double east_deg = length_m / metres_per_degree_lon;
  TinyMap map;
  map.nodes = {{1, kLat + half_width_deg, kLon},
               {2, kLat + half_width_deg, kLon + east_deg},
               {3, kLat - half_width_deg, kLon},
               {4, kLat - half_width_deg, kLon + east_deg}};
  map.ways = {
      {1, {1, 2}},
      {2, right_digitised_backwards ? std::vector<int64_t>{4, 3} : std::vector<int64_t>{3, 4}}};
  map.relations = {Lanelet(100, 1, 2, "    <tag k='subtype' v='road'/>\n")};
  return map;
}

geo::CityFrameParams TinyFrame() { return *geo::FrameAroundPoint(geo::LonLat{8.4, 49.0}, "tiny"); }

TEST(Lanelet2MapTest, KarlsruheCountsItsLaneletsBySubtypeAndKeepsTheDrivableOnes) {
  absl::StatusOr<Lanelet2Map> map = LoadLanelet2File(kKarlsruhe, KarlsruheFrame());
  ASSERT_TRUE(map.ok()) << map.status();
  const Lanelet2Report& report = map->report;
  EXPECT_EQ(report.num_lanelets, 371);
  EXPECT_EQ(report.lanelets_by_subtype.at("road"), 337);
  EXPECT_EQ(report.lanelets_by_subtype.at("bicycle_lane"), 14);
  EXPECT_EQ(report.lanelets_by_subtype.at("crosswalk"), 8);
  EXPECT_EQ(report.lanelets_by_subtype.at("highway"), 8);
  EXPECT_EQ(report.lanelets_by_subtype.at("rail"), 2);
  EXPECT_EQ(report.lanelets_by_subtype.at("walkway"), 2);
  // Road, highway and bicycle lanes become lanes; crosswalks, walkways and rails do not.
  EXPECT_EQ(report.num_kept, 337 + 8 + 14);
  // one_way=no on 77 roads and the 14 bicycle lanes ("false" on one crosswalk, dropped).
  EXPECT_EQ(report.num_two_way, 77 + 14);
  EXPECT_EQ(map->lanes.lane_segments.size(), static_cast<size_t>(report.num_kept + 91));
  EXPECT_EQ(map->lanelets.size(), 371u);
  // lat / lon only: Karlsruhe's nodes carry no local coordinates.
  EXPECT_EQ(report.nodes_from_local_xy, 0);
  EXPECT_GT(report.nodes_from_lat_lon, 0);
  EXPECT_GT(map->lanes.index.num_segments(), 0);
  // The opposite direction of a two-way lanelet is its own lane, numbered above every lanelet id,
  // along the reversed bounds.
  for (const LaneletInfo& info : map->lanelets) {
    if (!info.kept || info.one_way) continue;
    const HdLaneSegment* forward = FindLane(*map, info.id);
    EXPECT_GT(info.opposite_lane_id, map->lanelets.back().id);
    const HdLaneSegment* backward = FindLane(*map, info.opposite_lane_id);
    ASSERT_NE(forward, nullptr) << info.id;
    ASSERT_NE(backward, nullptr) << info.id;
    EXPECT_EQ(backward->left_boundary_city_m.front().x_m,
              forward->right_boundary_city_m.back().x_m);
    EXPECT_EQ(backward->right_boundary_city_m.back().y_m,
              forward->left_boundary_city_m.front().y_m);
  }
}

TEST(Lanelet2MapTest, KarlsruheWithoutTurnTagsFindsItsIntersectionsByTopology) {
  absl::StatusOr<Lanelet2Map> map = LoadLanelet2File(kKarlsruhe, KarlsruheFrame());
  ASSERT_TRUE(map.ok()) << map.status();
  std::map<IntersectionRule, int> by_rule;
  for (const LaneletInfo& info : map->lanelets) {
    EXPECT_TRUE(info.turn_direction.empty());
    if (info.is_intersection) {
      EXPECT_TRUE(info.kept) << info.id;
      ++by_rule[info.intersection_rule];
    }
  }
  EXPECT_GT(map->report.num_intersection, 0);
  EXPECT_LT(map->report.num_intersection, map->report.num_kept + map->report.num_two_way);
  EXPECT_GT(by_rule[IntersectionRule::kCrossing], 0);
  EXPECT_GT(by_rule[IntersectionRule::kRightOfWay], 0);
  EXPECT_EQ(by_rule[IntersectionRule::kTurnDirection], 0);
  // The lanelets a right_of_way element lists are intersection lanes.
  int listed = 0;
  for (const LaneletInfo& info : map->lanelets) {
    if (!info.kept) continue;
    for (const std::string& control : info.traffic_control) {
      if (control != "right_of_way") continue;
      ++listed;
      EXPECT_TRUE(info.is_intersection) << info.id;
    }
  }
  EXPECT_GT(listed, 0);
  // Every segment of an intersection lane carries the flag, and no other segment does.
  int flagged = 0;
  for (const LaneSegment& segment : map->lanes.index.AllSegments()) {
    const LaneletInfo* info = FindLanelet(*map, segment.polyline_id);
    if (info == nullptr) {
      for (const LaneletInfo& candidate : map->lanelets) {
        if (candidate.opposite_lane_id == segment.polyline_id) info = &candidate;
      }
    }
    ASSERT_NE(info, nullptr);
    EXPECT_EQ(segment.is_intersection, info->is_intersection) << segment.polyline_id;
    flagged += segment.is_intersection ? 1 : 0;
  }
  EXPECT_GT(flagged, 0);
}

TEST(Lanelet2MapTest, AutowareMapsDeclareTheirIntersectionsByTurnDirection) {
  absl::StatusOr<Lanelet2Map> map = LoadLanelet2File(kKashiwa, KashiwaGrid());
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->report.num_lanelets, 48);
  EXPECT_EQ(map->report.lanelets_by_subtype.at("road"), 40);
  EXPECT_EQ(map->report.lanelets_by_subtype.at("road_shoulder"), 4);
  EXPECT_EQ(map->report.lanelets_by_subtype.at("crosswalk"), 4);
  EXPECT_EQ(map->report.num_kept, 44);
  EXPECT_EQ(map->report.meta_format_version, "1");
  EXPECT_EQ(map->report.meta_map_version, "49");
  EXPECT_EQ(map->report.num_intersection, 18);
  for (const LaneletInfo& info : map->lanelets) {
    EXPECT_EQ(info.is_intersection, !info.turn_direction.empty()) << info.id;
    if (info.is_intersection) {
      EXPECT_EQ(info.intersection_rule, IntersectionRule::kTurnDirection);
    }
  }
  // Lanelets 13-18 approach a traffic light.
  const LaneletInfo* approach = FindLanelet(*map, 112);
  ASSERT_NE(approach, nullptr);
  EXPECT_FALSE(approach->is_intersection);
}

TEST(Lanelet2MapTest, AutowareNodesAreTakenFromLocalXyInTheirOwnMgrsGrid) {
  absl::StatusOr<Lanelet2Map> map = LoadLanelet2File(kKashiwa, KashiwaGrid());
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->report.nodes_from_lat_lon, 0);
  EXPECT_GT(map->report.nodes_from_local_xy, 0);
  EXPECT_EQ(map->report.nodes_with_ele, map->report.nodes_from_local_xy);

  // Lanelet 116: two straight two-node bounds, so its centreline is the mean of the bounds'
  // evenly spaced points, computed here from the file's local_x / local_y by hand.
  const HdLaneSegment* lane = FindLane(*map, 116);
  ASSERT_NE(lane, nullptr);
  EXPECT_DOUBLE_EQ(lane->left_boundary_city_m.front().x_m, 3757.2238);
  EXPECT_DOUBLE_EQ(lane->left_boundary_city_m.front().z_m, 19.278);
  const std::vector<const LanePolyline*> pieces = PiecesOf(*map, 116);
  ASSERT_EQ(pieces.size(), 1u);
  const std::vector<Point2>& centerline = pieces.front()->points_city_m;
  ASSERT_EQ(centerline.size(), 10u);
  EXPECT_NEAR(centerline.front().x_m, (3757.2238 + 3755.8483) / 2, 1e-9);
  EXPECT_NEAR(centerline.front().y_m, (73736.8172 + 73739.4237) / 2, 1e-9);
  EXPECT_NEAR(centerline.back().x_m, (3753.5679 + 3752.1991) / 2, 1e-9);
  EXPECT_NEAR(centerline.back().y_m, (73734.8893 + 73737.5597) / 2, 1e-9);
  const double left_x = 3757.2238 + 4.0 / 9.0 * (3753.5679 - 3757.2238);
  const double right_x = 3755.8483 + 4.0 / 9.0 * (3752.1991 - 3755.8483);
  EXPECT_NEAR(centerline[4].x_m, (left_x + right_x) / 2, 1e-9);
}

TEST(Lanelet2MapTest, LatLonAndLocalXyAgreeToTheCentimetreLibosmiumKeeps) {
  // In another frame the same nodes are projected from lat / lon, which libosmium keeps to 1e-7
  // degrees (1.1 cm north-south): both readings of the map agree to that.
  absl::StatusOr<Lanelet2Map> local = LoadLanelet2File(kKashiwa, KashiwaGrid());
  ASSERT_TRUE(local.ok()) << local.status();
  geo::CityFrameParams renamed = KashiwaGrid();
  renamed.origin_easting_m += 1e-9;  // not the declared grid: lat / lon are projected
  absl::StatusOr<Lanelet2Map> projected = LoadLanelet2File(kKashiwa, renamed);
  ASSERT_TRUE(projected.ok()) << projected.status();
  EXPECT_EQ(projected->report.nodes_from_local_xy, 0);
  const std::vector<LaneSegment> a = local->lanes.index.AllSegments();
  const std::vector<LaneSegment> b = projected->lanes.index.AllSegments();
  ASSERT_EQ(a.size(), b.size());
  double worst_m = 0.0;
  for (size_t s = 0; s < a.size(); ++s) {
    worst_m = std::max(worst_m, std::hypot(a[s].start_city_m.x_m - b[s].start_city_m.x_m,
                                           a[s].start_city_m.y_m - b[s].start_city_m.y_m));
  }
  EXPECT_LT(worst_m, 0.015);
}

TEST(Lanelet2MapTest, TheOwnFrameOfAMapIsTheOneItsNodesDeclare) {
  absl::StatusOr<geo::CityFrameParams> kashiwa = Lanelet2OwnFrame(ReadFile(kKashiwa));
  ASSERT_TRUE(kashiwa.ok()) << kashiwa.status();
  EXPECT_EQ(kashiwa->utm_zone, 54);
  EXPECT_EQ(kashiwa->origin_easting_m, KashiwaGrid().origin_easting_m);
  absl::StatusOr<geo::CityFrameParams> karlsruhe = Lanelet2OwnFrame(ReadFile(kKarlsruhe));
  ASSERT_TRUE(karlsruhe.ok()) << karlsruhe.status();
  EXPECT_EQ(karlsruhe->utm_zone, 32);
}

TEST(Lanelet2MapTest, ABoundDigitisedBackwardsGivesTheSameLane) {
  absl::StatusOr<Lanelet2Map> forward = ParseLanelet2Map(StraightRoad(30.0).Xml(), TinyFrame());
  absl::StatusOr<Lanelet2Map> backward =
      ParseLanelet2Map(StraightRoad(30.0, /*right_digitised_backwards=*/true).Xml(), TinyFrame());
  ASSERT_TRUE(forward.ok()) << forward.status();
  ASSERT_TRUE(backward.ok()) << backward.status();
  const std::vector<Point2>& a = forward->lanes.centerlines.at(0).points_city_m;
  const std::vector<Point2>& b = backward->lanes.centerlines.at(0).points_city_m;
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_NEAR(a[k].x_m, b[k].x_m, 1e-9);
    EXPECT_NEAR(a[k].y_m, b[k].y_m, 1e-9);
  }
  EXPECT_GT(a.back().x_m, a.front().x_m);  // eastwards, as its left bound runs
}

TEST(Lanelet2MapTest, ALongLaneletIsCutIntoPiecesOfAv2LaneLength) {
  absl::StatusOr<Lanelet2Map> map = ParseLanelet2Map(StraightRoad(200.0).Xml(), TinyFrame());
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->report.num_cut, 1);
  EXPECT_EQ(FindLanelet(*map, 100)->pieces, 3);  // ceil(200 / 90)
  const std::vector<const LanePolyline*> pieces = PiecesOf(*map, 100);
  ASSERT_EQ(pieces.size(), 3u);
  EXPECT_EQ(map->lanes.index.num_segments(), 27);
  const double total_m =
      pieces.back()->points_city_m.back().x_m - pieces.front()->points_city_m.front().x_m;
  EXPECT_NEAR(total_m, 200.0, 0.5);  // the test's degrees-to-metres is approximate
  for (size_t k = 0; k < pieces.size(); ++k) {
    EXPECT_EQ(pieces[k]->first_segment_index, static_cast<int>(9 * k));
    const double length_m =
        pieces[k]->points_city_m.back().x_m - pieces[k]->points_city_m.front().x_m;
    EXPECT_NEAR(length_m, total_m / 3.0, 1e-6) << k;
    if (k > 0) {
      EXPECT_NEAR(pieces[k]->points_city_m.front().x_m, pieces[k - 1]->points_city_m.back().x_m,
                  1e-9);
    }
  }
  // One lane segment, its bounds whole.
  ASSERT_EQ(map->lanes.lane_segments.size(), 1u);
  EXPECT_EQ(map->lanes.lane_segments[0].left_boundary_city_m.size(), 2u);
}

TEST(Lanelet2MapTest, AMalformedFileIsRefusedNamingTheElement) {
  struct Case {
    std::string name;
    std::string xml;
    std::string expected;
  };
  TinyMap missing_way = StraightRoad(30.0);
  missing_way.relations = {Lanelet(100, 1, 77)};
  TinyMap one_bound = StraightRoad(30.0);
  one_bound.relations = {
      "  <relation id='100'>\n    <member type='way' ref='1' role='left'/>\n"
      "    <tag k='type' v='lanelet'/>\n  </relation>\n"};
  TinyMap missing_node = StraightRoad(30.0);
  missing_node.ways[1].second = {3, 99};
  TinyMap short_bound = StraightRoad(30.0);
  short_bound.ways[1].second = {3};
  TinyMap bad_one_way = StraightRoad(30.0);
  bad_one_way.relations = {Lanelet(100, 1, 2, "    <tag k='one_way' v='maybe'/>\n")};
  const std::string non_numeric_lat = absl::StrReplaceAll(
      StraightRoad(30.0).Xml(), {{"<node id='3' lat='", "<node id='3' lat='x"}});
  std::string bad_ele = StraightRoad(30.0).Xml();
  bad_ele.replace(bad_ele.find("<node id='2'"), 0,
                  "<node id='9' lat='49' lon='8.4'><tag k='ele' v='high'/></node>\n");
  const std::vector<Case> cases = {
      {"missing member way", missing_way.Xml(), "relation 100: member way 77 is not in the file"},
      {"one bound", one_bound.Xml(), "relation 100: has 0 right way members"},
      {"missing way node", missing_node.Xml(), "way 2: node 99 is not in the file"},
      {"one-node bound", short_bound.Xml(), "way 2: has 1 nodes"},
      {"bad one_way", bad_one_way.Xml(), "relation 100: one_way \"maybe\""},
      {"non-numeric lat", non_numeric_lat, "node 3"},
      {"non-numeric ele", bad_ele, "node 9: ele \"high\" is not a number"},
      {"not XML", "this is not a map", "osm_xml"},
      {"truncated", StraightRoad(30.0).Xml().substr(0, 120), "line"},
      {"deep",
       absl::StrCat("<osm>", std::string(100, 'x'),
                    absl::StrJoin(std::vector<std::string>(70, "<a>"), ""), "</osm>"),
       "nested deeper than 64"},
  };
  for (const Case& c : cases) {
    absl::StatusOr<Lanelet2Map> map = ParseLanelet2Map(c.xml, TinyFrame());
    ASSERT_FALSE(map.ok()) << c.name;
    EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(std::string(map.status().message()), HasSubstr("invalid_map")) << c.name;
    EXPECT_THAT(std::string(map.status().message()), HasSubstr(c.expected)) << c.name;
  }
}

TEST(Lanelet2MapTest, AFileOverTheSizeLimitIsRefusedBeforeItIsParsed) {
  // 100 MB: refused from its size, without being read or parsed.
  const std::filesystem::path big = std::filesystem::temp_directory_path() / "lanelet2_100mb.osm";
  {
    std::ofstream out(big, std::ios::binary);
    out << "<osm version='0.6'>";
    out.seekp(100'000'000 - 7);
    out << "</osm>\n";
  }
  absl::StatusOr<Lanelet2Map> map = LoadLanelet2File(big, TinyFrame());
  std::filesystem::remove(big);
  ASSERT_FALSE(map.ok());
  EXPECT_EQ(map.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(map.status().message()), HasSubstr("over the limit of 33554432"));

  const std::string xml(size_t{33} << 20, ' ');
  absl::StatusOr<Lanelet2Map> inline_map = ParseLanelet2Map(xml, TinyFrame());
  ASSERT_FALSE(inline_map.ok());
  EXPECT_THAT(std::string(inline_map.status().message()), HasSubstr("osm_xml: 34603008 bytes"));
}

TEST(Lanelet2MapTest, AMissingFileIsNotFound) {
  absl::StatusOr<Lanelet2Map> map = LoadLanelet2File("/nonexistent/map.osm", TinyFrame());
  ASSERT_FALSE(map.ok());
  EXPECT_EQ(map.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(map.status().message()), HasSubstr("/nonexistent/map.osm"));
}

TEST(Lanelet2MapTest, AMapWithoutDrivableLaneletsHasNoLanes) {
  TinyMap walk = StraightRoad(30.0);
  walk.relations = {Lanelet(100, 1, 2, "    <tag k='subtype' v='walkway'/>\n")};
  absl::StatusOr<Lanelet2Map> map = ParseLanelet2Map(walk.Xml(), TinyFrame());
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->report.num_kept, 0);
  EXPECT_EQ(map->lanes.index.num_segments(), 0);
  EXPECT_FALSE(FindLanelet(*map, 100)->one_way);  // a walkway's default
}

}  // namespace
}  // namespace hivt::map
