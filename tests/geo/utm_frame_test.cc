// Tests for geo/utm_frame: zones, frames at an origin and around a point, in both hemispheres.
#include "geo/utm_frame.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geo/city_frame.h"
#include "geo/geo_test_util.h"

namespace hivt::geo {
namespace {

constexpr LonLat kSydney{151.2153, -33.8568};
constexpr LonLat kVaduz{9.521, 47.141};
constexpr LonLat kKashiwa{139.9, 35.9};
constexpr LonLat kQuito{-78.5, -0.2};  // just south of the equator

TEST(UtmFrameTest, ZonesAreSixDegreesFromTheAntimeridian) {
  EXPECT_EQ(UtmZoneOfLongitude(-180.0), 1);
  EXPECT_EQ(UtmZoneOfLongitude(-174.0001), 1);
  EXPECT_EQ(UtmZoneOfLongitude(-174.0), 2);
  EXPECT_EQ(UtmZoneOfLongitude(0.0), 31);
  EXPECT_EQ(UtmZoneOfLongitude(-0.0001), 30);
  EXPECT_EQ(UtmZoneOfLongitude(kVaduz.lon_deg), 32);
  EXPECT_EQ(UtmZoneOfLongitude(kKashiwa.lon_deg), 54);
  EXPECT_EQ(UtmZoneOfLongitude(kSydney.lon_deg), 56);
  EXPECT_EQ(UtmZoneOfLongitude(179.9999), 60);
  EXPECT_EQ(UtmZoneOfLongitude(180.0), 1);
  EXPECT_EQ(UtmZoneOfLongitude(360.0 + 9.5), 32);
  EXPECT_EQ(UtmZoneOfLongitude(-360.0 + 9.5), 32);
  // No Norway exception: Bergen's coast (5.3 E) stays in zone 31, not MGRS's 32V.
  EXPECT_EQ(UtmZoneOfLongitude(5.3), 31);
  EXPECT_EQ(UtmZoneOfLongitude(NAN), 0);
}

TEST(UtmFrameTest, FrameAtAnOriginHasItsUtmCoordinatesAsOffsets) {
  absl::StatusOr<CityFrameParams> sydney = UtmFrameAt(kSydney, 0, "sydney");
  ASSERT_TRUE(sydney.ok()) << sydney.status();
  EXPECT_EQ(sydney->code, "sydney");
  EXPECT_EQ(sydney->city_name, "");
  EXPECT_EQ(sydney->utm_zone, 56);
  EXPECT_EQ(sydney->origin_lat_deg, kSydney.lat_deg);
  EXPECT_EQ(sydney->origin_lon_deg, kSydney.lon_deg);
  // GeoConvert -u -p 6: 56s 334900.569652 6252288.752888; UTM north drops the 10,000 km.
  EXPECT_NEAR(sydney->origin_easting_m, 334900.569652, 1e-6);
  EXPECT_NEAR(sydney->origin_northing_m, 6252288.752888 - 10'000'000.0, 1e-6);

  absl::StatusOr<CityFrameParams> vaduz = UtmFrameAt(kVaduz, 0, "vaduz");
  ASSERT_TRUE(vaduz.ok()) << vaduz.status();
  EXPECT_EQ(vaduz->utm_zone, 32);
  EXPECT_NEAR(vaduz->origin_easting_m, 539504.961763, 1e-6);  // GeoConvert: 32n
  EXPECT_NEAR(vaduz->origin_northing_m, 5220964.785702, 1e-6);
}

TEST(UtmFrameTest, AnExplicitZoneIsKept) {
  absl::StatusOr<CityFrameParams> vaduz = UtmFrameAt(kVaduz, 33, "vaduz-33");
  ASSERT_TRUE(vaduz.ok()) << vaduz.status();
  EXPECT_EQ(vaduz->utm_zone, 33);
  EXPECT_LT(vaduz->origin_easting_m, 500'000.0) << "west of zone 33's central meridian (15 E)";
}

TEST(UtmFrameTest, BadZonesAndOriginsAreInvalidArguments) {
  for (const int zone : {-1, 61}) {
    absl::StatusOr<CityFrameParams> params = UtmFrameAt(kVaduz, zone, "vaduz");
    EXPECT_EQ(params.status().code(), absl::StatusCode::kInvalidArgument) << zone;
    EXPECT_THAT(std::string(params.status().message()), testing::HasSubstr("vaduz")) << zone;
  }
  EXPECT_EQ(UtmFrameAt(LonLat{NAN, 1.0}, 0, "x").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(FrameAroundPoint(LonLat{1.0, INFINITY}, "x").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CreateUtmGrid(0).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(UtmFrameTest, FrameAroundAPointIsOnTheKilometreGridOfItsZone) {
  for (const LonLat point : {kSydney, kVaduz, kKashiwa, kQuito}) {
    absl::StatusOr<CityFrameParams> params = FrameAroundPoint(point, "around");
    ASSERT_TRUE(params.ok()) << params.status();
    EXPECT_EQ(params->code, "around");
    EXPECT_EQ(params->utm_zone, UtmZoneOfLongitude(point.lon_deg));
    EXPECT_EQ(std::fmod(params->origin_easting_m, 1000.0), 0.0) << params->origin_easting_m;
    EXPECT_EQ(std::fmod(params->origin_northing_m, 1000.0), 0.0) << params->origin_northing_m;
    EXPECT_EQ(params->origin_northing_m < 0.0, point.lat_deg < 0.0);
    absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create(*params);
    ASSERT_TRUE(frame.ok()) << frame.status();
    const CityPoint at_point = *(*frame)->ToCity(point);
    EXPECT_LE(std::abs(at_point.x_m), 500.0);
    EXPECT_LE(std::abs(at_point.y_m), 500.0);
    // origin_lat/lon are the grid point's own.
    const CityPoint origin =
        *(*frame)->ToCity(LonLat{params->origin_lon_deg, params->origin_lat_deg});
    EXPECT_LT(std::hypot(origin.x_m, origin.y_m), 1e-6);
    // Neighbours in one grid cell share the frame.
    const CityFrameParams neighbour = *FrameAroundPoint(
        *(*frame)->ToWgs84(CityPoint{at_point.x_m * 0.5, at_point.y_m * 0.5}), "around");
    EXPECT_EQ(neighbour.origin_easting_m, params->origin_easting_m);
    EXPECT_EQ(neighbour.origin_northing_m, params->origin_northing_m);
  }
}

TEST(UtmFrameTest, FramesRoundTripPointsUnderAMillimetreInBothHemispheres) {
  double max_error_m = 0.0;
  for (const LonLat origin : {kSydney, kVaduz, kKashiwa, kQuito}) {
    for (const bool around : {false, true}) {
      absl::StatusOr<CityFrameParams> params =
          around ? FrameAroundPoint(origin, "p") : UtmFrameAt(origin, 0, "p");
      ASSERT_TRUE(params.ok()) << params.status();
      absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create(*params);
      ASSERT_TRUE(frame.ok()) << frame.status();
      const CityPoint at_origin = *(*frame)->ToCity(origin);
      if (!around) {
        EXPECT_LT(std::hypot(at_origin.x_m, at_origin.y_m), 1e-6);
      }
      for (const double east_m : {-20'000.0, -1'234.5, 0.0, 7'000.0, 20'000.0}) {
        for (const double north_m : {-20'000.0, 0.0, 3'456.7, 20'000.0}) {
          const LonLat point = Offset(origin, east_m, north_m);
          const CityPoint city = *(*frame)->ToCity(point);
          const LonLat back = *(*frame)->ToWgs84(city);
          const CityPoint again = *(*frame)->ToCity(back);
          max_error_m = std::max({max_error_m, DistanceM(back, point), DistanceM(again, city)});
        }
      }
    }
  }
  EXPECT_LT(max_error_m, 1e-3);
  std::cout << "UTM frames: max round-trip error " << max_error_m << " m\n";
}

}  // namespace
}  // namespace hivt::geo
