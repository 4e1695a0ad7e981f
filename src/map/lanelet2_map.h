// Lanelet2 maps: OSM XML with `type=lanelet` relations, the HD maps of Autoware-style stacks, read
// with libosmium into the HdMap an AV2 log map becomes. Each kept lanelet's two bounds go through
// the HD path's own LaneCenterline (docs/spec/preprocessing.md 7.1), so HD and Lanelet2 lanes reach
// the model the same way (docs/maps.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

#include "geo/city_frame.h"
#include "map/hd_map_loader.h"
#include "map/region_area.h"

namespace hivt::map {

struct Lanelet2Options {
  // Lanelet subtypes that become lanes: the ones a vehicle may drive, and the bicycle and bus lanes
  // that AV2 maps hand the model too (lane_type BIKE, BUS). Crosswalks, walkways, stairs and rails
  // are dropped: HiVT has no pedestrian-crossing input (docs/spec/preprocessing.md 7.3).
  std::vector<std::string> lane_subtypes = {"road",        "highway",      "road_shoulder",
                                            "bus_lane",    "bicycle_lane", "emergency_lane",
                                            "play_street", "exit"};
  // A lanelet whose bounds run longer than this is cut into equal pieces no longer than it, each
  // with its own 10-point centreline, so its vectors keep the scale of AV2's: the longest AV2 lane
  // segment bound in the 19 shared log maps is 89.1 m (median 17 m). No AV2 lane is cut.
  double max_piece_length_m = 90.0;
  HdMapOptions hd;  // centreline points and index cell size, as for HD maps
  // Checked before the XML is parsed, as the JSON of an inline HD map is (32 MiB, depth 64).
  size_t max_bytes = size_t{32} << 20;
  int max_xml_depth = 64;
  absl::Status Validate() const;
};

// Why a lanelet counts as an intersection lane (is_intersection, docs/maps.md).
enum class IntersectionRule {
  kNone,
  kTurnDirection,  // it has a turn_direction tag (maps with such tags use only this rule)
  kTrafficLight,   // it starts at the stop line of a traffic light: a successor of a lanelet
                   // that references a traffic_light element
  kRightOfWay,     // a right_of_way element lists it (right_of_way / yield) or it references one
  kCrossing,       // its centreline crosses that of a lanelet it is not adjacent or next to
  kMerge,          // it shares a successor with a lanelet it is not adjacent to
};

// One lanelet relation as read, kept or not.
struct LaneletInfo {
  int64_t id = 0;
  std::string subtype;         // as tagged ("road", "crosswalk", ...); "road" when untagged
  std::string turn_direction;  // "left", "right", "straight" or empty
  bool one_way = true;         // `one_way`, else the subtype's default (road: yes, walkway: no)
  bool kept = false;           // became a lane (lane_subtypes)
  bool is_intersection = false;
  IntersectionRule intersection_rule = IntersectionRule::kNone;
  int64_t left_way = 0;
  int64_t right_way = 0;
  std::vector<int64_t> regulatory_elements;  // the elements it references
  std::vector<std::string> traffic_control;  // their subtypes: traffic_light, right_of_way, ...
  double length_m = 0.0;  // the mean of its two bounds' lengths, in the map's frame
  int pieces = 0;         // centreline pieces per direction (0 when not kept)
  // A kept two-way lanelet's lane in the opposite direction: an id above every lanelet id of the
  // file, given in lanelet id order (ids may be negative: editors number new objects so); 0 when
  // it has none.
  int64_t opposite_lane_id = 0;
};

// What a read found, for logs, inspect and the tests.
struct Lanelet2Report {
  int64_t num_nodes = 0;
  int64_t num_ways = 0;
  int64_t num_relations = 0;
  int64_t num_lanelets = 0;
  std::map<std::string, int64_t> lanelets_by_subtype;
  int64_t num_kept = 0;
  int64_t num_two_way = 0;  // kept lanelets with one_way=no: one lane per direction
  int64_t num_cut = 0;      // kept lanelets cut into pieces
  int64_t num_intersection = 0;
  int64_t num_regulatory_elements = 0;
  // Where the kept lanes' nodes came from: their local_x / local_y in the map's own frame (used
  // when it is the frame asked for), or lat / lon projected into it.
  int64_t nodes_from_local_xy = 0;
  int64_t nodes_from_lat_lon = 0;
  int64_t nodes_with_ele = 0;
  // Autoware's `<MetaInfo format_version=".." map_version=".."/>`, which libosmium does not read;
  // empty when the file has none.
  std::string meta_format_version;
  std::string meta_map_version;
  // Of the file LoadLanelet2File read; empty for bytes parsed in memory, which the HD map store
  // has hashed already (their content id).
  std::string source_sha256;
};

// A Lanelet2 map built in one frame. Plain immutable data once built.
struct Lanelet2Map {
  geo::CityFrameParams frame;  // the frame its lanes are in
  // The lanes as an HD map: one HdLaneSegment per kept lanelet and direction (the lanelet's id,
  // LaneletInfo::opposite_lane_id for the opposite direction of a two-way one), its centreline in
  // one or more pieces sharing the lane's id (LanePolyline::first_segment_index counts on along
  // the lanelet).
  HdMap lanes;
  std::vector<LaneletInfo> lanelets;  // every lanelet relation, by id
  RegionArea area;                    // the hull of the kept lanes' nodes, in WGS84
  Lanelet2Report report;

  size_t ApproximateBytes() const;
};

// Parses a whole Lanelet2 .osm file held in memory into `frame`. Nodes carrying `local_x` and
// `local_y` in `frame` are taken as they are: an Autoware map's nodes (their `mgrs_code` names an
// MGRS square, whose LOCAL_UTM frame must be `frame`) and a converted AV2 map's (`city_frame` names
// the AV2 city). Any other node is projected from its lat / lon; z comes from `ele` when every node
// of a lanelet's bounds has one, else is 0.
//
// INVALID_ARGUMENT (reason invalid_map), naming the element: bytes over max_bytes or XML nested
// deeper than max_xml_depth (both before parsing), XML that does not parse, a node whose lat or lon
// is not a number or off the globe, a lanelet without exactly one left and one right way, a member
// way or way node not in the file, a bound with fewer than two nodes, a node projecting outside
// kMaxMapCoordinateM. A map without kept lanelets is valid (no lanes).
absl::StatusOr<Lanelet2Map> ParseLanelet2Map(absl::string_view osm_xml,
                                             const geo::CityFrameParams& frame,
                                             const Lanelet2Options& options = {});

// Reads and parses a Lanelet2 .osm file: NOT_FOUND when it cannot be read, otherwise as
// ParseLanelet2Map with the file's path in the message.
absl::StatusOr<Lanelet2Map> LoadLanelet2File(const std::filesystem::path& path,
                                             const geo::CityFrameParams& frame,
                                             const Lanelet2Options& options = {});

struct MapRegion;

// A preloaded Lanelet2 map as a region of the RegionCache that holds them
// (RegionCacheOptions::load): the lanes of `file` built in `frame`, as load `version` of the map
// `name`. Fails as LoadLanelet2File does.
absl::StatusOr<std::shared_ptr<const MapRegion>> LoadLanelet2Region(
    const std::filesystem::path& file, std::string_view name, const geo::CityFrameParams& frame,
    const Lanelet2Options& options, int64_t version = 1);

// The frame a Lanelet2 file declares for its own nodes, for tools that read a map without a scene:
// the LOCAL_UTM frame of the MGRS square in its nodes' `mgrs_code`, the AV2 city frame in their
// `city_frame`, else a frame made around its first node (geo::FrameAroundPoint).
absl::StatusOr<geo::CityFrameParams> Lanelet2OwnFrame(absl::string_view osm_xml);

// ParseLanelet2Map in Lanelet2OwnFrame(osm_xml), reading the bytes once: for tools that read a map
// without a scene.
absl::StatusOr<Lanelet2Map> ParseLanelet2MapInOwnFrame(absl::string_view osm_xml,
                                                       const Lanelet2Options& options = {});

// "none", "turn_direction", "traffic_light", "right_of_way", "crossing", "merge".
absl::string_view IntersectionRuleName(IntersectionRule rule);

}  // namespace hivt::map
