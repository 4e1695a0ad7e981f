// Lanelet2 OSM XML through the Lanelet2 parser (lanelets, bounds, intersection rules, centreline
// pieces, lane index) in the Pittsburgh frame, the frame the file declares for itself, and a lane
// query around the first centreline point.
#include <absl/strings/string_view.h>

#include "fuzz_target.h"
#include "geo/city_frame.h"
#include "map/lanelet2_map.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const hivt::geo::CityFrameParams frame = *hivt::geo::FindAv2CityFrame("PIT");
  const absl::string_view osm_xml(reinterpret_cast<const char*>(data), size);
  (void)hivt::map::Lanelet2OwnFrame(osm_xml);
  absl::StatusOr<hivt::map::Lanelet2Map> map = hivt::map::ParseLanelet2Map(osm_xml, frame);
  if (!map.ok() || map->lanes.centerlines.empty() ||
      map->lanes.centerlines[0].points_city_m.empty()) {
    return 0;
  }
  const hivt::map::Point2 near = map->lanes.centerlines[0].points_city_m[0];
  const std::vector<int32_t> found = map->lanes.index.SegmentsNear({&near, 1}, 50.0);
  (void)map->lanes.index.Segments(found);
  return 0;
}
