// UTM zones and frames; the projection itself is CityFrame's with a zero origin.
#include "geo/utm_frame.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <utility>

#include <absl/strings/str_cat.h>

namespace hivt::geo {
namespace {

constexpr double kGridStepM = 1000.0;

}  // namespace

absl::StatusOr<std::unique_ptr<CityFrame>> CreateUtmGrid(int utm_zone) {
  CityFrameParams params;
  params.code = absl::StrCat("UTM zone ", utm_zone);
  params.utm_zone = utm_zone;
  return CityFrame::Create(params);
}

int UtmZoneOfLongitude(double lon_deg) {
  if (!std::isfinite(lon_deg)) return 0;
  const double wrapped = lon_deg - 360.0 * std::floor((lon_deg + 180.0) / 360.0);  // [-180, 180)
  const int zone = static_cast<int>(std::floor((wrapped + 180.0) / 6.0)) + 1;
  return std::min(zone, 60);  // rounding can put 180 - 1e-15 at 360 / 6 = 60 exactly
}

absl::StatusOr<CityFrameParams> UtmFrameAt(LonLat origin, int utm_zone, std::string name) {
  if (!std::isfinite(origin.lon_deg) || !std::isfinite(origin.lat_deg)) {
    return absl::InvalidArgumentError(absl::StrCat("UTM frame ", name, ": origin (lon ",
                                                   origin.lon_deg, ", lat ", origin.lat_deg,
                                                   ") not finite"));
  }
  if (utm_zone < 0 || utm_zone > 60) {
    return absl::InvalidArgumentError(absl::StrCat("UTM frame ", name, ": utm_zone ", utm_zone,
                                                   " not in 1..60 (0: the origin's)"));
  }
  const int zone = utm_zone == 0 ? UtmZoneOfLongitude(origin.lon_deg) : utm_zone;
  absl::StatusOr<std::unique_ptr<CityFrame>> grid = CreateUtmGrid(zone);
  if (!grid.ok()) return grid.status();
  absl::StatusOr<CityPoint> utm = (*grid)->ToCity(origin);
  if (!utm.ok()) return utm.status();
  CityFrameParams params;
  params.code = std::move(name);
  params.origin_lat_deg = origin.lat_deg;
  params.origin_lon_deg = origin.lon_deg;
  params.utm_zone = zone;
  params.origin_easting_m = utm->x_m;
  params.origin_northing_m = utm->y_m;
  return params;
}

absl::StatusOr<CityFrameParams> FrameAroundPoint(LonLat point, std::string name) {
  absl::StatusOr<CityFrameParams> at_point = UtmFrameAt(point, 0, std::move(name));
  if (!at_point.ok()) return at_point.status();
  const CityPoint snapped{std::round(at_point->origin_easting_m / kGridStepM) * kGridStepM,
                          std::round(at_point->origin_northing_m / kGridStepM) * kGridStepM};
  absl::StatusOr<std::unique_ptr<CityFrame>> grid = CreateUtmGrid(at_point->utm_zone);
  if (!grid.ok()) return grid.status();
  absl::StatusOr<LonLat> origin = (*grid)->ToWgs84(snapped);
  if (!origin.ok()) return origin.status();
  CityFrameParams params = *std::move(at_point);
  params.origin_lat_deg = origin->lat_deg;
  params.origin_lon_deg = origin->lon_deg;
  params.origin_easting_m = snapped.x_m;
  params.origin_northing_m = snapped.y_m;
  return params;
}

}  // namespace hivt::geo
