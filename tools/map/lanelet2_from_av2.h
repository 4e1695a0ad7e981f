// An AV2 log map as a Lanelet2 file (OSM XML 0.6 with `type=lanelet` relations), for the parity
// tests of the Lanelet2 map source against the HD one and for demos: a bundled scene's map served
// either way must give the same lane features (docs/maps.md). Not a general exporter: drivable
// areas, pedestrian crossings, lane mark types (every bound is `line_thin` / `dashed`) and
// neighbour links are not carried, and there are no regulatory elements (AV2 maps have none).
//
// What the file holds, in this order:
// - one node per distinct boundary point (exact (x, y, z) equality, so lanes that meet share their
//   end nodes: Lanelet2 topology comes from them), ids 1, 2, ... in first-seen order (lanes by id,
//   left bound, then right bound). lat / lon (10 decimals) from the city frame, and the tags
//   `local_x`, `local_y`, `ele` (the city-frame x, y, z in shortest round-trip form: libosmium
//   keeps lat / lon to 1e-7 degrees, about 1 cm, so the parser reads these when it serves the map
//   in the same frame) and `city_frame` (the AV2 code);
// - two ways per lane, left then right bound, in the lane's direction, ids 1, 2, ...;
// - one relation per lane whose id is the AV2 lane id (the parser orders lanes by id): `subtype`
//   road (VEHICLE, OTHER), bicycle_lane (BIKE) or bus_lane (BUS), `one_way=yes`,
//   `location=urban`, and on intersection lanes only a `turn_direction` (TurnDirectionOfLane).
// The same map always gives the same bytes.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

#include "geo/city_frame.h"
#include "map/hd_map_loader.h"

namespace hivt::map_tool {

struct Lanelet2Conversion {
  std::string osm_xml;
  int64_t num_lanes = 0;
  int64_t num_nodes = 0;
  int64_t num_ways = 0;
  int64_t num_intersection_lanes = 0;
};

// Writes `map`, whose coordinates are in the AV2 city frame `frame`, as a Lanelet2 file.
// INVALID_ARGUMENT naming the lane when a boundary has fewer than two points (a Lanelet2 bound is
// a line string); the error of geo::CityFrame when a point does not convert to WGS84.
absl::StatusOr<Lanelet2Conversion> ConvertAv2ToLanelet2(const map::HdMap& map,
                                                        const geo::CityFrameParams& frame);

// "left", "right" or "straight": the heading change of the lane's 10-point centreline, from the
// direction of its first segment to that of its last, wrapped to (-pi, pi]: beyond +30 degrees
// left, below -30 degrees right.
absl::string_view TurnDirectionOfLane(const map::HdLaneSegment& lane);

// The city code in an AV2 sensor-log archive's name, `log_map_archive_<log>____<CITY>_city_<n>
// .json` ("PIT"); nullopt when the name has no such suffix (motion-forecasting archives).
std::optional<std::string> CityCodeOfArchiveName(const std::filesystem::path& archive);

}  // namespace hivt::map_tool
