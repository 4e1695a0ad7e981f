// An OSM file (HIVT_FUZZ_OSM_SUFFIX: ".osm" for XML, ".osm.pbf" for PBF) through libosmium
// reading, the lane features in the Pittsburgh frame, and the region's lane index.
#include <memory>

#include "fuzz_target.h"
#include "geo/city_frame.h"
#include "map/lane_index.h"
#include "map/osm_lanes.h"
#include "temp_input_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::unique_ptr<hivt::geo::CityFrame> frame = *hivt::geo::CityFrame::Create("PIT");
  const hivt::fuzz::TempInputFile file(data, size, HIVT_FUZZ_OSM_SUFFIX);
  absl::StatusOr<hivt::map::OsmLanes> lanes = hivt::map::LoadOsmLanes(file.path(), *frame);
  if (!lanes.ok()) return 0;
  (void)hivt::map::LaneIndex::Build(lanes->polylines);
  return 0;
}
