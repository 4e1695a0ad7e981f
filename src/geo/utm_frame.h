// UTM-north frames for places outside the AV2 cities: a frame at a given origin, and the frame the
// service makes up around a point that no region covers (docs/api.md section 2).
#pragma once

#include <memory>
#include <string>

#include <absl/status/statusor.h>

#include "geo/city_frame.h"

namespace hivt::geo {

// The standard 6-degree UTM zone (1-60) of a longitude, any longitude wrapped into [-180, 180):
// zone 1 starts at 180 W, and 180 E is zone 1 again. The Norway (32V) and Svalbard (31X-37X)
// exceptions are not applied: frames only need a zone whose scale error stays small, and a
// standard zone is never farther than 3 degrees from its central meridian. 0 for a non-finite
// longitude.
int UtmZoneOfLongitude(double lon_deg);

// A zone's plain UTM-north grid as a frame with origin (0, 0): eastings with the 500 km false
// easting, northings from the equator (negative south of it). InvalidArgument outside 1..60.
absl::StatusOr<std::unique_ptr<CityFrame>> CreateUtmGrid(int utm_zone);

// A UTM-north frame in `utm_zone` (0: the zone of `origin`) whose origin is `origin`: the
// origin's easting/northing are its UTM coordinates (south of the equator the northing is
// negative: UTM north has no false northing), origin_lat/lon are `origin`, `code` is `name`, and
// `city_name` is empty. InvalidArgument for a zone outside 0..60 or a non-finite origin.
absl::StatusOr<CityFrameParams> UtmFrameAt(LonLat origin, int utm_zone, std::string name);

// The frame for a point no region covers: the zone of `point`, origin at the point's UTM
// coordinates rounded to the nearest kilometre (so the point lies within 708 m of it), and
// origin_lat/lon those of the rounded grid point. The same point always gives the same frame, and
// so do its neighbours in one grid cell, so the frames a caller meets repeat.
absl::StatusOr<CityFrameParams> FrameAroundPoint(LonLat point, std::string name);

}  // namespace hivt::geo
