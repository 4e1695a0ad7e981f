// OSM bytes (HIVT_FUZZ_OSM_SUFFIX: ".osm" for XML, ".osm.pbf" for PBF) through libosmium
// parsing, the lane features in the Pittsburgh frame, and the region's lane index.
#include <memory>

#include "fuzz_target.h"
#include "geo/city_frame.h"
#include "map/lane_index.h"
#include "map/osm_lanes.h"
#include "map/osm_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::unique_ptr<hivt::geo::CityFrame> frame = *hivt::geo::CityFrame::Create("PIT");
  absl::StatusOr<hivt::map::OsmRoadNetwork> network = hivt::map::ParseOsmRoadNetwork(
      absl::string_view(reinterpret_cast<const char*>(data), size), "input" HIVT_FUZZ_OSM_SUFFIX);
  if (!network.ok()) return 0;
  absl::StatusOr<hivt::map::OsmLanes> lanes = hivt::map::BuildOsmLanes(*network, *frame);
  if (!lanes.ok()) return 0;
  (void)hivt::map::LaneIndex::Build(lanes->polylines);
  return 0;
}
