// Tests for tools/map/lanelet2_from_av2: a bundled AV2 log map as Lanelet2, read back with
// libosmium: one lanelet per lane with its id and bounds, node coordinates that read back exactly,
// shared nodes, turn directions on the intersection lanes only, the same bytes every time; and read
// by map::ParseLanelet2Map (the lane features' parity with the HD path is the parser's tests').
#include "map/lanelet2_from_av2.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_split.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <osmium/handler.hpp>
#include <osmium/io/xml_input.hpp>
#include <osmium/osm/node.hpp>
#include <osmium/osm/relation.hpp>
#include <osmium/osm/way.hpp>
#include <osmium/visitor.hpp>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/paths.h"
#include "common/status_macros.h"
#include "geo/city_frame.h"
#include "map/hd_map_loader.h"
#include "map/lanelet2_map.h"

namespace hivt::map_tool {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr char kScene[] = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";

using Tags = std::map<std::string, std::string>;

Tags TagsOf(const osmium::TagList& list) {
  Tags tags;
  for (const osmium::Tag& tag : list) tags[tag.key()] = tag.value();
  return tags;
}

struct Member {
  char type;  // 'n', 'w', 'r'
  int64_t ref;
  std::string role;
};

// The file as libosmium reads it (lat / lon are left out: libosmium keeps them to 1e-7 degrees).
struct ReadBack : osmium::handler::Handler {
  std::map<int64_t, Tags> node_tags;
  std::map<int64_t, std::vector<int64_t>> way_nodes;
  std::map<int64_t, Tags> way_tags;
  std::vector<int64_t> relation_ids;  // in file order
  std::map<int64_t, std::vector<Member>> relation_members;
  std::map<int64_t, Tags> relation_tags;

  void node(const osmium::Node& node) { node_tags[node.id()] = TagsOf(node.tags()); }
  void way(const osmium::Way& way) {
    for (const osmium::NodeRef& ref : way.nodes()) way_nodes[way.id()].push_back(ref.ref());
    way_tags[way.id()] = TagsOf(way.tags());
  }
  void relation(const osmium::Relation& relation) {
    relation_ids.push_back(relation.id());
    for (const osmium::RelationMember& member : relation.members()) {
      relation_members[relation.id()].push_back(
          {osmium::item_type_to_char(member.type()), member.ref(), member.role()});
    }
    relation_tags[relation.id()] = TagsOf(relation.tags());
  }

  // A node's city-frame point from its local_x / local_y / ele.
  map::Point3 PointOf(int64_t node) const {
    const Tags& tags = node_tags.at(node);
    return {std::strtod(tags.at("local_x").c_str(), nullptr),
            std::strtod(tags.at("local_y").c_str(), nullptr),
            std::strtod(tags.at("ele").c_str(), nullptr)};
  }
};

// The bundled map, converted once for the suite.
struct BundledConversion {
  absl::Status status;  // of reading, converting and reading back
  geo::CityFrameParams frame;
  map::HdMap map;
  Lanelet2Conversion conversion;
  ReadBack read;
};

absl::Status ConvertBundledMapInto(BundledConversion& bundled) {
  const fs::path scene = SourceDir() / "data/scenes" / kScene;
  std::ifstream meta_file(scene / "meta.json");
  const std::string city = nlohmann::json::parse(meta_file).at("city").get<std::string>();
  HIVT_ASSIGN_OR_RETURN(bundled.frame, geo::FindAv2CityFrame(city));
  HIVT_ASSIGN_OR_RETURN(bundled.map, map::LoadHdMapFile(scene / (std::string("log_map_archive_") +
                                                                 kScene + ".json")));
  HIVT_ASSIGN_OR_RETURN(bundled.conversion, ConvertAv2ToLanelet2(bundled.map, bundled.frame));
  const fs::path file =
      fs::temp_directory_path() / ("lanelet2_from_av2_" + std::to_string(getpid()) + ".osm");
  HIVT_RETURN_IF_ERROR(WriteFileAtomically(file, bundled.conversion.osm_xml));
  osmium::io::Reader reader{osmium::io::File(file.string())};
  osmium::apply(reader, bundled.read);
  reader.close();
  fs::remove(file);
  return absl::OkStatus();
}

class Lanelet2FromAv2Test : public ::testing::Test {
 protected:
  static const BundledConversion& Bundled() {
    static const BundledConversion* const bundled = [] {
      auto* converted = new BundledConversion;
      converted->status = ConvertBundledMapInto(*converted);
      return converted;
    }();
    return *bundled;
  }

  void SetUp() override { ASSERT_TRUE(Bundled().status.ok()) << Bundled().status; }

  const geo::CityFrameParams& frame_ = Bundled().frame;
  const map::HdMap& map_ = Bundled().map;
  const Lanelet2Conversion& conversion_ = Bundled().conversion;
  const ReadBack& read_ = Bundled().read;
};

void ExpectSamePoints(const std::vector<map::Point3>& actual, const std::vector<map::Point3>& want,
                      const std::string& what) {
  ASSERT_EQ(actual.size(), want.size()) << what;
  for (size_t i = 0; i < want.size(); ++i) {
    // Exact: the tags carry each coordinate in shortest round-trip form.
    EXPECT_EQ(actual[i].x_m, want[i].x_m) << what << " point " << i;
    EXPECT_EQ(actual[i].y_m, want[i].y_m) << what << " point " << i;
    EXPECT_EQ(actual[i].z_m, want[i].z_m) << what << " point " << i;
  }
}

TEST_F(Lanelet2FromAv2Test, WritesOneLaneletPerLaneWithItsIdAndBothBoundsExactly) {
  ASSERT_EQ(read_.relation_ids.size(), map_.lane_segments.size());
  EXPECT_EQ(conversion_.num_lanes, static_cast<int64_t>(map_.lane_segments.size()));
  EXPECT_EQ(conversion_.num_ways, static_cast<int64_t>(read_.way_nodes.size()));
  EXPECT_EQ(conversion_.num_nodes, static_cast<int64_t>(read_.node_tags.size()));
  for (size_t i = 0; i < map_.lane_segments.size(); ++i) {
    const map::HdLaneSegment& lane = map_.lane_segments[i];
    ASSERT_EQ(read_.relation_ids[i], lane.id);
    const std::vector<Member>& members = read_.relation_members.at(lane.id);
    ASSERT_EQ(members.size(), 2u) << lane.id;
    EXPECT_EQ(members[0].type, 'w');
    EXPECT_EQ(members[0].role, "left");
    EXPECT_EQ(members[1].type, 'w');
    EXPECT_EQ(members[1].role, "right");
    for (const auto& [member, bound] : {std::pair{members[0], &lane.left_boundary_city_m},
                                        std::pair{members[1], &lane.right_boundary_city_m}}) {
      std::vector<map::Point3> points;
      for (int64_t node : read_.way_nodes.at(member.ref)) points.push_back(read_.PointOf(node));
      ExpectSamePoints(points, *bound, absl::StrCat("lane ", lane.id, " ", member.role));
      EXPECT_EQ(read_.way_tags.at(member.ref),
                (Tags{{"type", "line_thin"}, {"subtype", "dashed"}}));
    }
    const Tags& tags = read_.relation_tags.at(lane.id);
    EXPECT_EQ(tags.at("type"), "lanelet");
    EXPECT_EQ(tags.at("subtype"), lane.lane_type == map::LaneType::kBike  ? "bicycle_lane"
                                  : lane.lane_type == map::LaneType::kBus ? "bus_lane"
                                                                          : "road");
    EXPECT_EQ(tags.at("one_way"), "yes");
    EXPECT_EQ(tags.at("location"), "urban");
  }
}

TEST_F(Lanelet2FromAv2Test, EveryNodeNamesTheCityFrame) {
  for (const auto& [id, tags] : read_.node_tags) EXPECT_EQ(tags.at("city_frame"), "ATX") << id;
}

TEST_F(Lanelet2FromAv2Test, LatLonRoundTripsThroughTheCityFrameWithinAMillimetre) {
  // Scanned from the text: libosmium would round them to 1e-7 degrees (about 1 cm).
  std::vector<geo::LonLat> wgs84;
  std::vector<int64_t> ids;
  for (absl::string_view line : absl::StrSplit(conversion_.osm_xml, '\n')) {
    long long id = 0;
    double lat = 0, lon = 0;
    if (std::sscanf(std::string(line).c_str(), "  <node id=\"%lld\" lat=\"%lf\" lon=\"%lf\"", &id,
                    &lat, &lon) == 3) {
      ids.push_back(id);
      wgs84.push_back({lon, lat});
    }
  }
  ASSERT_EQ(static_cast<int64_t>(ids.size()), conversion_.num_nodes);
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> city_frame = geo::CityFrame::Create(frame_);
  ASSERT_TRUE(city_frame.ok()) << city_frame.status();
  std::vector<geo::CityPoint> city(wgs84.size());
  ASSERT_TRUE((*city_frame)->ToCity(wgs84, absl::MakeSpan(city)).ok());
  for (size_t i = 0; i < ids.size(); ++i) {
    const map::Point3 local = read_.PointOf(ids[i]);
    EXPECT_NEAR(city[i].x_m, local.x_m, 1e-3) << "node " << ids[i];
    EXPECT_NEAR(city[i].y_m, local.y_m, 1e-3) << "node " << ids[i];
  }
}

TEST_F(Lanelet2FromAv2Test, LanesThatShareABoundaryPointShareItsNode) {
  std::set<std::tuple<double, double, double>> distinct;
  size_t boundary_points = 0;
  for (const map::HdLaneSegment& lane : map_.lane_segments) {
    for (const auto* bound : {&lane.left_boundary_city_m, &lane.right_boundary_city_m}) {
      boundary_points += bound->size();
      for (const map::Point3& p : *bound) distinct.insert({p.x_m, p.y_m, p.z_m});
    }
  }
  EXPECT_LT(read_.node_tags.size(), boundary_points);
  EXPECT_EQ(read_.node_tags.size(), distinct.size());
  std::set<std::tuple<double, double, double>> nodes;
  for (const auto& [id, tags] : read_.node_tags) {
    const map::Point3 p = read_.PointOf(id);
    EXPECT_TRUE(nodes.insert({p.x_m, p.y_m, p.z_m}).second) << "node " << id << " is a duplicate";
  }
}

TEST_F(Lanelet2FromAv2Test, OnlyIntersectionLanesCarryTheirTurnDirection) {
  int64_t intersection_lanes = 0;
  for (const map::HdLaneSegment& lane : map_.lane_segments) {
    const Tags& tags = read_.relation_tags.at(lane.id);
    if (lane.is_intersection) {
      ++intersection_lanes;
      ASSERT_TRUE(tags.count("turn_direction")) << lane.id;
      EXPECT_EQ(tags.at("turn_direction"), TurnDirectionOfLane(lane)) << lane.id;
    } else {
      EXPECT_FALSE(tags.count("turn_direction")) << lane.id;
    }
  }
  EXPECT_GT(intersection_lanes, 0);
  EXPECT_EQ(conversion_.num_intersection_lanes, intersection_lanes);
}

TEST_F(Lanelet2FromAv2Test, TheSameMapGivesTheSameBytes) {
  absl::StatusOr<Lanelet2Conversion> again = ConvertAv2ToLanelet2(map_, frame_);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->osm_xml, conversion_.osm_xml);
}

TEST_F(Lanelet2FromAv2Test, TheLanelet2ParserReadsAsManyLanesAsTheHdMapFromTheLocalTags) {
  absl::StatusOr<map::Lanelet2Map> parsed = map::ParseLanelet2Map(conversion_.osm_xml, frame_);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->lanes.lane_segments.size(), map_.lane_segments.size());
  EXPECT_EQ(parsed->report.nodes_from_lat_lon, 0);
}

// A lane 3 m wide along a quarter circle of radius 20 m from the origin, heading +x at first:
// counter-clockwise (a left turn) or clockwise.
map::HdLaneSegment QuarterTurn(bool counter_clockwise) {
  map::HdLaneSegment lane;
  lane.is_intersection = true;
  const double side = counter_clockwise ? 1.0 : -1.0;
  for (int k = 0; k <= 8; ++k) {
    const double angle = M_PI / 2.0 * k / 8.0;
    const double x = 20.0 * std::sin(angle);
    const double y = side * 20.0 * (1.0 - std::cos(angle));
    // The unit normal to the left of the heading (cos, side * sin).
    const double left_x = -side * std::sin(angle);
    const double left_y = std::cos(angle);
    lane.left_boundary_city_m.push_back({x + 1.5 * left_x, y + 1.5 * left_y, 0.0});
    lane.right_boundary_city_m.push_back({x - 1.5 * left_x, y - 1.5 * left_y, 0.0});
  }
  return lane;
}

TEST(TurnDirectionOfLaneTest, NamesAQuarterTurnByItsSideAndAStraightLaneStraight) {
  EXPECT_EQ(TurnDirectionOfLane(QuarterTurn(true)), "left");
  EXPECT_EQ(TurnDirectionOfLane(QuarterTurn(false)), "right");
  map::HdLaneSegment straight;
  straight.left_boundary_city_m = {{0, 1.5, 0}, {20, 1.6, 0}, {40, 2.0, 0}};
  straight.right_boundary_city_m = {{0, -1.5, 0}, {40, -1.0, 0}};
  EXPECT_EQ(TurnDirectionOfLane(straight), "straight");
}

TEST(CityCodeOfArchiveNameTest, ReadsTheCityOfASensorLogArchiveOnly) {
  EXPECT_EQ(CityCodeOfArchiveName("/x/log_map_archive_0c6e62d7-bdfa____PIT_city_31785.json"),
            "PIT");
  EXPECT_EQ(CityCodeOfArchiveName(std::string("log_map_archive_") + kScene + ".json"),
            std::nullopt);
  EXPECT_EQ(CityCodeOfArchiveName("log_map_archive_a____PIT_city_.json"), std::nullopt);
  EXPECT_EQ(CityCodeOfArchiveName("log_map_archive_a____PIT_city_1.json.bak"), std::nullopt);
}

TEST(ConvertAv2ToLanelet2Test, RefusesABoundOfOnePointNamingTheLane) {
  map::HdMap map;
  map::HdLaneSegment& lane = map.lane_segments.emplace_back();
  lane.id = 42;
  lane.left_boundary_city_m = {{0, 1, 0}};
  lane.right_boundary_city_m = {{0, -1, 0}, {10, -1, 0}};
  absl::StatusOr<Lanelet2Conversion> conversion =
      ConvertAv2ToLanelet2(map, *geo::FindAv2CityFrame("PIT"));
  EXPECT_EQ(conversion.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(conversion.status().message()), HasSubstr("lane segment 42"));
}

}  // namespace
}  // namespace hivt::map_tool
