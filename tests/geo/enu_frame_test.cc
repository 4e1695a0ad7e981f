// Tests for geo::EnuFrame: the tangent plane against a closed-form ECEF offset, round trips up to
// 10 km in both hemispheres, the plane axes of true east and north, and the 10 km bound.
#include "geo/enu_frame.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geo/geo_test_util.h"

namespace hivt::geo {
namespace {

constexpr double kRadPerDeg = M_PI / 180.0;

// Tangent points in both hemispheres, on the equator and far north.
constexpr LonLat kOrigins[] = {{139.9, 35.9},         // Kashiwa
                               {151.2153, -33.8568},  // Sydney
                               {-78.5, -0.2},         // Quito
                               {18.95, 69.65},        // Tromso
                               {9.521, 47.141}};      // Vaduz

std::unique_ptr<EnuFrame> MakeFrame(LonLat origin) {
  absl::StatusOr<std::unique_ptr<EnuFrame>> frame = EnuFrame::Create(origin);
  EXPECT_TRUE(frame.ok()) << frame.status();
  return frame.ok() ? *std::move(frame) : nullptr;
}

// Plane points on rings of 1, 5 and 10 km in 16 directions.
std::vector<EnuPoint> PlanePoints() {
  std::vector<EnuPoint> points = {{0.0, 0.0}};
  for (const double radius_m : {1'000.0, 5'000.0, kMaxEnuDistanceM}) {
    for (int k = 0; k < 16; ++k) {
      const double angle = 2.0 * M_PI * k / 16.0;
      points.push_back(EnuPoint{radius_m * std::cos(angle), radius_m * std::sin(angle)});
    }
  }
  return points;
}

double DistanceM(EnuPoint a, EnuPoint b) {
  return std::hypot(a.east_m - b.east_m, a.north_m - b.north_m);
}

// Earth-centred coordinates of a point on the WGS84 ellipsoid, written out independently of
// enu_frame.cc.
std::array<double, 3> Ecef(LonLat p) {
  constexpr double kA = 6'378'137.0, kE2 = 0.0066943799901413165;
  const double lat = p.lat_deg * kRadPerDeg, lon = p.lon_deg * kRadPerDeg;
  const double n = kA / std::sqrt(1.0 - kE2 * std::sin(lat) * std::sin(lat));
  return {n * std::cos(lat) * std::cos(lon), n * std::cos(lat) * std::sin(lon),
          n * (1.0 - kE2) * std::sin(lat)};
}

TEST(EnuFrameTest, PlaneCoordinatesAreTheOffsetAlongTheOriginsEastAndNorth) {
  for (const LonLat origin : kOrigins) {
    std::unique_ptr<EnuFrame> frame = MakeFrame(origin);
    ASSERT_NE(frame, nullptr);
    const double lat = origin.lat_deg * kRadPerDeg, lon = origin.lon_deg * kRadPerDeg;
    const std::array<double, 3> east = {-std::sin(lon), std::cos(lon), 0.0};
    const std::array<double, 3> north = {-std::sin(lat) * std::cos(lon),
                                         -std::sin(lat) * std::sin(lon), std::cos(lat)};
    const std::array<double, 3> o = Ecef(origin);
    for (const LonLat p : {Offset(origin, 3'000.0, -4'000.0), Offset(origin, -7'000.0, 7'000.0)}) {
      EnuPoint enu;
      ASSERT_TRUE(frame->ToEnu({p}, absl::MakeSpan(&enu, 1)).ok());
      const std::array<double, 3> q = Ecef(p);
      double expected_east = 0.0, expected_north = 0.0;
      for (int k = 0; k < 3; ++k) {
        expected_east += (q[k] - o[k]) * east[k];
        expected_north += (q[k] - o[k]) * north[k];
      }
      EXPECT_NEAR(enu.east_m, expected_east, 1e-6);
      EXPECT_NEAR(enu.north_m, expected_north, 1e-6);
    }
  }
}

TEST(EnuFrameTest, RoundTripsStayUnderAMillimetreUpToTenKilometres) {
  const std::vector<EnuPoint> plane = PlanePoints();
  double max_plane_error_m = 0.0, max_ground_error_m = 0.0;
  for (const LonLat origin : kOrigins) {
    std::unique_ptr<EnuFrame> frame = MakeFrame(origin);
    ASSERT_NE(frame, nullptr);
    // Plane -> ground -> plane.
    std::vector<LonLat> ground(plane.size());
    ASSERT_TRUE(frame->ToWgs84(plane, absl::MakeSpan(ground)).ok());
    std::vector<EnuPoint> plane_again(plane.size());
    ASSERT_TRUE(frame->ToEnu(ground, absl::MakeSpan(plane_again)).ok());
    for (size_t i = 0; i < plane.size(); ++i) {
      const double error_m = DistanceM(plane_again[i], plane[i]);
      max_plane_error_m = std::max(max_plane_error_m, error_m);
      EXPECT_LT(error_m, 1e-3) << "origin " << origin.lat_deg << " point " << i;
    }
    // Ground -> plane -> ground, for ground points about as far out.
    std::vector<LonLat> start;
    start.reserve(plane.size());
    for (const EnuPoint& p : plane) {
      start.push_back(Offset(origin, 0.99 * p.east_m, 0.99 * p.north_m));
    }
    std::vector<EnuPoint> enu(start.size());
    ASSERT_TRUE(frame->ToEnu(start, absl::MakeSpan(enu)).ok());
    std::vector<LonLat> back(start.size());
    ASSERT_TRUE(frame->ToWgs84(enu, absl::MakeSpan(back)).ok());
    for (size_t i = 0; i < start.size(); ++i) {
      ASSERT_TRUE(ValidateEnuDistance(enu[i]).ok()) << enu[i].east_m << ", " << enu[i].north_m;
      const double error_m = DistanceM(back[i], start[i]);
      max_ground_error_m = std::max(max_ground_error_m, error_m);
      EXPECT_LT(error_m, 1e-3) << "origin " << origin.lat_deg << " point " << i;
    }
  }
  std::cout << "ENU: max plane->WGS84->plane " << max_plane_error_m << " m, WGS84->plane->WGS84 "
            << max_ground_error_m << " m\n";
}

TEST(EnuFrameTest, APlanePointGoesToTheGroundAlongTheOriginsNormal) {
  // (e, n) comes back as the ground point d^2/2R below the plane along the origin's normal, with
  // the same e and n: dropping it along its own vertical instead would shift it by d^3 / 2R^2,
  // 12 mm at 10 km.
  const LonLat origin = kOrigins[0];
  std::unique_ptr<EnuFrame> frame = MakeFrame(origin);
  ASSERT_NE(frame, nullptr);
  const EnuPoint plane{kMaxEnuDistanceM, 0.0};
  LonLat ground;
  ASSERT_TRUE(frame->ToWgs84({plane}, absl::MakeSpan(&ground, 1)).ok());
  const double lat = origin.lat_deg * kRadPerDeg, lon = origin.lon_deg * kRadPerDeg;
  const std::array<double, 3> east = {-std::sin(lon), std::cos(lon), 0.0};
  const std::array<double, 3> up = {std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon),
                                    std::sin(lat)};
  const std::array<double, 3> a = Ecef(origin), b = Ecef(ground);
  double along_east_m = 0.0, along_up_m = 0.0;
  for (int k = 0; k < 3; ++k) {
    along_east_m += (b[k] - a[k]) * east[k];
    along_up_m += (b[k] - a[k]) * up[k];
  }
  EXPECT_NEAR(along_east_m, plane.east_m, 1e-6);
  // Eastwards the ellipsoid curves with the prime vertical radius N.
  constexpr double kA = 6'378'137.0, kE2 = 0.0066943799901413165;
  const double prime_vertical_m = kA / std::sqrt(1.0 - kE2 * std::sin(lat) * std::sin(lat));
  EXPECT_NEAR(along_up_m, -plane.east_m * plane.east_m / (2.0 * prime_vertical_m), 1e-3);
}

TEST(EnuFrameTest, AxesAreThePlaneImagesOfStepsTowardsTrueEastAndNorth) {
  for (const LonLat origin : kOrigins) {
    std::unique_ptr<EnuFrame> frame = MakeFrame(origin);
    ASSERT_NE(frame, nullptr);
    const EnuPlaneAxes at_origin = frame->AxesAt(origin);
    EXPECT_NEAR(at_origin.true_east_angle_rad, 0.0, 1e-15);
    EXPECT_NEAR(at_origin.true_east.east_m, 1.0, 1e-15);
    EXPECT_NEAR(at_origin.true_north.north_m, 1.0, 1e-15);
    for (const EnuPoint& p : PlanePoints()) {
      LonLat point;
      ASSERT_TRUE(frame->ToWgs84({p}, absl::MakeSpan(&point, 1)).ok());
      // Steps of 1 m on the ellipsoid either side of the point towards true east, true north and
      // a heading, and their plane images. Central differences: the curvature of the lat/lon
      // lines cancels, and PROJ's rounding (~1e-9 m) stays near 1e-9 of the step.
      const double lat = point.lat_deg * kRadPerDeg;
      constexpr double kA = 6'378'137.0, kE2 = 0.0066943799901413165;
      const double w = 1.0 - kE2 * std::sin(lat) * std::sin(lat);
      const double east_deg = 1.0 / (kA / std::sqrt(w) * std::cos(lat)) / kRadPerDeg;
      const double north_deg = 1.0 / (kA * (1.0 - kE2) / std::pow(w, 1.5)) / kRadPerDeg;
      constexpr double kHeading = 0.7;  // counter-clockwise from true east at the point
      const double directions[3][2] = {
          {1.0, 0.0}, {0.0, 1.0}, {std::cos(kHeading), std::sin(kHeading)}};
      std::vector<LonLat> steps;
      for (const auto& d : directions) {
        for (const double sign : {-1.0, 1.0}) {
          steps.push_back(LonLat{point.lon_deg + sign * d[0] * east_deg,
                                 point.lat_deg + sign * d[1] * north_deg});
        }
      }
      std::vector<EnuPoint> ends(steps.size());
      ASSERT_TRUE(frame->ToEnu(steps, absl::MakeSpan(ends)).ok());
      std::vector<EnuPoint> images;
      for (size_t k = 0; k < 3; ++k) {
        images.push_back(EnuPoint{(ends[2 * k + 1].east_m - ends[2 * k].east_m) / 2.0,
                                  (ends[2 * k + 1].north_m - ends[2 * k].north_m) / 2.0});
      }
      const EnuPlaneAxes axes = frame->AxesAt(point);
      EXPECT_NEAR(images[0].east_m, axes.true_east.east_m, 1e-8);
      EXPECT_NEAR(images[0].north_m, axes.true_east.north_m, 1e-8);
      EXPECT_NEAR(images[1].east_m, axes.true_north.east_m, 1e-8);
      EXPECT_NEAR(images[1].north_m, axes.true_north.north_m, 1e-8);
      EXPECT_NEAR(axes.true_east_angle_rad,
                  std::atan2(axes.true_east.north_m, axes.true_east.east_m), 1e-15);
      // A heading turns through the images exactly, not by the east angle alone.
      const EnuPoint heading_image{
          std::cos(kHeading) * axes.true_east.east_m + std::sin(kHeading) * axes.true_north.east_m,
          std::cos(kHeading) * axes.true_east.north_m +
              std::sin(kHeading) * axes.true_north.north_m};
      EXPECT_NEAR(std::atan2(heading_image.north_m, heading_image.east_m),
                  std::atan2(images[2].north_m, images[2].east_m), 1e-8);
      // True north is a quarter turn from true east on the plane, up to the plane's shear:
      // (d/R)^2 / 2, 1.23e-6 rad at 10 km.
      const double north_angle = std::atan2(axes.true_north.north_m, axes.true_north.east_m);
      EXPECT_NEAR(north_angle - axes.true_east_angle_rad, M_PI / 2.0, 1.3e-6);
    }
  }
}

TEST(EnuFrameTest, TrueEastTurnsByTheLongitudeDifferenceTimesSinLatitude) {
  const LonLat origin{9.521, 45.0};
  std::unique_ptr<EnuFrame> frame = MakeFrame(origin);
  ASSERT_NE(frame, nullptr);
  LonLat east_of_origin;
  ASSERT_TRUE(
      frame->ToWgs84({EnuPoint{kMaxEnuDistanceM, 0.0}}, absl::MakeSpan(&east_of_origin, 1)).ok());
  const double angle = frame->AxesAt(east_of_origin).true_east_angle_rad;
  EXPECT_NEAR(angle,
              (east_of_origin.lon_deg - origin.lon_deg) * kRadPerDeg * std::sin(45.0 * kRadPerDeg),
              1e-8);
  EXPECT_GT(angle, 1.5e-3) << "large enough that a service turning headings must apply it";
}

TEST(EnuFrameTest, ValidationRejectsPointsBeyondTenKilometresAndNonFinitePoints) {
  EXPECT_TRUE(ValidateEnuDistance(EnuPoint{0.0, 0.0}).ok());
  EXPECT_TRUE(ValidateEnuDistance(EnuPoint{6'000.0, -8'000.0}).ok());  // exactly 10 km
  absl::Status far = ValidateEnuDistance(EnuPoint{6'000.0, -8'000.1});
  EXPECT_EQ(far.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(far.message()), testing::HasSubstr("east 6000.000, north -8000.100"));
  EXPECT_THAT(std::string(far.message()), testing::HasSubstr("within 10 km"));
  EXPECT_EQ(ValidateEnuDistance(EnuPoint{NAN, 0.0}).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ValidateEnuDistance(EnuPoint{0.0, INFINITY}).code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(EnuFrameTest, RejectsBadOriginsNonFinitePointsAndMismatchedSizes) {
  for (const LonLat origin : {LonLat{NAN, 0.0}, LonLat{0.0, 90.5}, LonLat{INFINITY, 10.0}}) {
    EXPECT_EQ(EnuFrame::Create(origin).status().code(), absl::StatusCode::kInvalidArgument);
  }
  std::unique_ptr<EnuFrame> frame = MakeFrame(kOrigins[0]);
  ASSERT_NE(frame, nullptr);
  std::vector<EnuPoint> one(1);
  std::vector<LonLat> two(2, kOrigins[0]);
  EXPECT_EQ(frame->ToEnu(two, absl::MakeSpan(one)).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(frame->ToWgs84(one, absl::MakeSpan(two)).code(), absl::StatusCode::kInvalidArgument);
  LonLat out;
  EXPECT_EQ(frame->ToWgs84({EnuPoint{NAN, 0.0}}, absl::MakeSpan(&out, 1)).code(),
            absl::StatusCode::kInvalidArgument);
  EnuPoint enu;
  EXPECT_EQ(frame->ToEnu({LonLat{0.0, NAN}}, absl::MakeSpan(&enu, 1)).code(),
            absl::StatusCode::kInvalidArgument);
  // A plane point whose normal line passes beside the earth.
  EXPECT_EQ(frame->ToWgs84({EnuPoint{2e7, 0.0}}, absl::MakeSpan(&out, 1)).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(frame->ToEnu({}, {}).ok());
  EXPECT_TRUE(frame->ToWgs84({}, {}).ok());
}

TEST(EnuFrameTest, AFrameMovedToAnotherThreadConvertsAsBefore) {
  std::unique_ptr<EnuFrame> frame = MakeFrame(kOrigins[1]);
  ASSERT_NE(frame, nullptr);
  const LonLat point = Offset(kOrigins[1], 1'234.0, -567.0);
  EnuPoint before, after;
  ASSERT_TRUE(frame->ToEnu({point}, absl::MakeSpan(&before, 1)).ok());
  std::thread worker([moved = std::move(frame), point, &after]() mutable {
    EXPECT_TRUE(moved->ToEnu({point}, absl::MakeSpan(&after, 1)).ok());
  });
  worker.join();
  EXPECT_EQ(after.east_m, before.east_m);
  EXPECT_EQ(after.north_m, before.north_m);
  EXPECT_EQ(frame, nullptr);
}

}  // namespace
}  // namespace hivt::geo
