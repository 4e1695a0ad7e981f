// AV2 log map archive JSON through the HD map loader (boundaries, centerlines, lane index) and a
// lane query around the first centreline point.
#include <absl/strings/string_view.h>

#include "fuzz_target.h"
#include "map/hd_map_loader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  absl::StatusOr<hivt::map::HdMap> map =
      hivt::map::ParseHdMapJson(absl::string_view(reinterpret_cast<const char*>(data), size));
  if (!map.ok() || map->centerlines.empty() || map->centerlines[0].points_city_m.empty()) return 0;
  const hivt::map::Point2 near = map->centerlines[0].points_city_m[0];
  const std::vector<int32_t> found = map->index.SegmentsNear({&near, 1}, 50.0);
  (void)map->index.Segments(found);
  return 0;
}
