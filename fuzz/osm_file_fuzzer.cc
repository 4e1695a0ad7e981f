// OSM bytes (HIVT_FUZZ_OSM_SUFFIX: ".osm" for XML, ".osm.pbf" for PBF) through libosmium
// parsing, the lane features in the Pittsburgh frame, and the region's lane index.
#include <algorithm>
#include <memory>

#include "fuzz_target.h"
#include "geo/city_frame.h"
#include "map/lane_index.h"
#include "map/osm_lanes.h"
#include "map/osm_loader.h"

namespace {

// Lanes and index take time proportional to the length of the roads (a piece per 1.5 m): a
// mutated coordinate turns a 100 m excerpt into a 1 000 km road and one execution into seconds of
// the same loops. Networks wider than this are parsed but not built; the lane index's limits on
// absurd extents have unit tests of their own.
constexpr double kMaxSpanDeg = 0.05;  // about 5 km

bool SmallEnough(const hivt::map::OsmRoadNetwork& network) {
  double min_lon = 180, max_lon = -180, min_lat = 90, max_lat = -90;
  for (const hivt::map::OsmWayNode& node : network.way_nodes) {
    if (!node.present()) continue;
    min_lon = std::min(min_lon, node.lon_deg);
    max_lon = std::max(max_lon, node.lon_deg);
    min_lat = std::min(min_lat, node.lat_deg);
    max_lat = std::max(max_lat, node.lat_deg);
  }
  return max_lon - min_lon <= kMaxSpanDeg && max_lat - min_lat <= kMaxSpanDeg;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::unique_ptr<hivt::geo::CityFrame> frame = *hivt::geo::CityFrame::Create("PIT");
  absl::StatusOr<hivt::map::OsmRoadNetwork> network = hivt::map::ParseOsmRoadNetwork(
      absl::string_view(reinterpret_cast<const char*>(data), size), "input" HIVT_FUZZ_OSM_SUFFIX);
  if (!network.ok() || !SmallEnough(*network)) return 0;
  absl::StatusOr<hivt::map::OsmLanes> lanes = hivt::map::BuildOsmLanes(*network, *frame);
  if (!lanes.ok()) return 0;
  (void)hivt::map::LaneIndex::Build(lanes->polylines);
  return 0;
}
