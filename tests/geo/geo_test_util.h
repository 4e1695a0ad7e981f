// Helpers shared by the geo tests: distances between WGS84 points in metres, and skipping when the
// shared data are absent.
#pragma once

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "geo/city_frame.h"

namespace hivt::geo {

// Metres per degree of latitude (and of longitude at the equator), close enough for tolerances.
inline constexpr double kMetresPerDegree = 111'320.0;

inline double DistanceM(LonLat a, LonLat b) {
  const double east_m =
      (a.lon_deg - b.lon_deg) * kMetresPerDegree * std::cos(a.lat_deg * M_PI / 180.0);
  const double north_m = (a.lat_deg - b.lat_deg) * kMetresPerDegree;
  return std::hypot(east_m, north_m);
}

inline double DistanceM(CityPoint a, CityPoint b) {
  return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m);
}

// The point `east_m` and `north_m` from `origin` on a sphere of the mean radius: close enough to
// place test points at a chosen distance (within 0.5 %).
inline LonLat Offset(LonLat origin, double east_m, double north_m) {
  return LonLat{
      origin.lon_deg + east_m / (kMetresPerDegree * std::cos(origin.lat_deg * M_PI / 180.0)),
      origin.lat_deg + north_m / kMetresPerDegree};
}

}  // namespace hivt::geo

// Skips (with the path) when the shared data are absent; the embedded frames work without them.
#define HIVT_SKIP_IF_MISSING(path) \
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data absent: " << (path)
