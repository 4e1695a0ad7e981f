// Tests for geo::CityFrame: the compiled-in frames against data/geo, and PROJ conversions.
#include "geo/city_frame.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <proj.h>

#include "common/paths.h"
#include "geo/geo_test_util.h"

namespace hivt::geo {
namespace {

struct TestPoint {
  std::string code;
  std::string city_name;
  CityPoint city;
  LonLat wgs84;
};

std::vector<TestPoint> ReadTestPoints(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::vector<TestPoint> points;
  std::string line;
  std::getline(in, line);  // header: city,city_name,x,y,lat,lon
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream fields(line);
    std::vector<std::string> f;
    for (std::string field; std::getline(fields, field, ',');) f.push_back(field);
    if (f.size() != 6) {
      ADD_FAILURE() << path << ": bad row " << line;
      continue;
    }
    points.push_back(TestPoint{f[0], f[1], CityPoint{std::stod(f[2]), std::stod(f[3])},
                               LonLat{std::stod(f[5]), std::stod(f[4])}});
  }
  return points;
}

std::unique_ptr<CityFrame> MakeFrame(std::string_view code) {
  absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create(code);
  EXPECT_TRUE(frame.ok()) << code << ": " << frame.status();
  return frame.ok() ? *std::move(frame) : nullptr;
}

TEST(CityFrameTest, EmbeddedFramesEqualAv2CityFramesJson) {
  const std::filesystem::path path = SharedPath("data/geo/av2_city_frames.json");
  HIVT_SKIP_IF_MISSING(path);
  std::ifstream in(path);
  const nlohmann::json json = nlohmann::json::parse(in);
  ASSERT_EQ(json.size(), Av2CityFrames().size()) << path;
  for (const auto& [code, frame] : json.items()) {
    absl::StatusOr<CityFrameParams> params = FindAv2CityFrame(code);
    ASSERT_TRUE(params.ok()) << code << ": " << params.status();
    // Exact: the literals in city_frame.cc are the JSON's digits, so they parse to the same double.
    EXPECT_EQ(params->code, code);
    EXPECT_EQ(params->city_name, frame.at("city_name").get<std::string>()) << code;
    EXPECT_EQ(params->origin_lat_deg, frame.at("origin_lat").get<double>()) << code;
    EXPECT_EQ(params->origin_lon_deg, frame.at("origin_lon").get<double>()) << code;
    EXPECT_EQ(params->utm_zone, frame.at("utm_zone").get<int>()) << code;
    EXPECT_EQ(frame.at("hemisphere").get<std::string>(), "N") << code;
    EXPECT_EQ(params->origin_easting_m, frame.at("origin_easting_m").get<double>()) << code;
    EXPECT_EQ(params->origin_northing_m, frame.at("origin_northing_m").get<double>()) << code;
    EXPECT_EQ(CityToLonLatPipeline(*params), frame.at("pipeline_city_to_lonlat").get<std::string>())
        << code;
  }
}

TEST(CityFrameTest, FindsFramesByCodeAndBySceneCityName) {
  EXPECT_EQ(FindAv2CityFrame("PIT")->city_name, "pittsburgh");
  EXPECT_EQ(FindAv2CityFrame("palo-alto")->code, "PAO");
  EXPECT_EQ(FindAv2CityFrame("washington-dc")->code, "WDC");
}

TEST(CityFrameTest, UnknownCityIsNotFound) {
  absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create("berlin");
  EXPECT_EQ(frame.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(frame.status().message()), testing::HasSubstr("berlin"));
  // Codes are case-sensitive, as the scene CSV and the JSON spell them.
  EXPECT_FALSE(FindAv2CityFrame("atx").ok());
}

TEST(CityFrameTest, OriginLatLonMapsToTheFrameOrigin) {
  for (const CityFrameParams& params : Av2CityFrames()) {
    std::unique_ptr<CityFrame> frame = MakeFrame(params.code);
    ASSERT_NE(frame, nullptr);
    absl::StatusOr<CityPoint> origin =
        frame->ToCity(LonLat{params.origin_lon_deg, params.origin_lat_deg});
    ASSERT_TRUE(origin.ok()) << params.code << ": " << origin.status();
    // The JSON's easting/northing were computed from its lat/lon; 1 mm allows their rounding.
    EXPECT_NEAR(origin->x_m, 0.0, 1e-3) << params.code;
    EXPECT_NEAR(origin->y_m, 0.0, 1e-3) << params.code;
  }
}

TEST(CityFrameTest, ConvertsReferenceTestPointsWithinOneCentimetre) {
  const std::filesystem::path path = SharedPath("data/geo/city_to_wgs84_testpoints.csv");
  HIVT_SKIP_IF_MISSING(path);
  const std::vector<TestPoint> points = ReadTestPoints(path);
  ASSERT_GE(points.size(), 6u) << path;
  for (const TestPoint& point : points) {
    std::unique_ptr<CityFrame> frame = MakeFrame(point.code);
    ASSERT_NE(frame, nullptr);
    EXPECT_EQ(frame->Params().city_name, point.city_name);
    absl::StatusOr<LonLat> wgs84 = frame->ToWgs84(point.city);
    ASSERT_TRUE(wgs84.ok()) << point.code << ": " << wgs84.status();
    absl::StatusOr<CityPoint> city = frame->ToCity(point.wgs84);
    ASSERT_TRUE(city.ok()) << point.code << ": " << city.status();
    // The CSV's 10 decimals of a degree are ~1e-5 m; 1 cm is the budget for OSM positions.
    EXPECT_LE(DistanceM(*wgs84, point.wgs84), 0.01)
        << point.code << " (" << point.city.x_m << ", " << point.city.y_m << ")";
    EXPECT_LE(DistanceM(*city, point.city), 0.01)
        << point.code << " (" << point.city.x_m << ", " << point.city.y_m << ")";
  }
}

TEST(CityFrameTest, RoundTripsThroughWgs84UnderTenMicrometres) {
  for (const CityFrameParams& params : Av2CityFrames()) {
    std::unique_ptr<CityFrame> frame = MakeFrame(params.code);
    ASSERT_NE(frame, nullptr);
    for (const CityPoint start : {CityPoint{0.0, 0.0}, CityPoint{1234.5, -678.9},
                                  CityPoint{-2500.0, 4000.0}, CityPoint{20'000.0, 15'000.0}}) {
      absl::StatusOr<LonLat> wgs84 = frame->ToWgs84(start);
      ASSERT_TRUE(wgs84.ok()) << params.code << ": " << wgs84.status();
      absl::StatusOr<CityPoint> back = frame->ToCity(*wgs84);
      ASSERT_TRUE(back.ok()) << params.code << ": " << back.status();
      // spec/osm_map.md section 4 asks for under 10 um.
      EXPECT_LT(DistanceM(*back, start), 10e-6)
          << params.code << " (" << start.x_m << ", " << start.y_m << ")";
    }
  }
}

TEST(CityFrameTest, BatchedConversionEqualsPointByPointConversion) {
  std::unique_ptr<CityFrame> frame = MakeFrame("MIA");
  ASSERT_NE(frame, nullptr);
  std::vector<LonLat> wgs84;
  wgs84.reserve(100);
  for (int i = 0; i < 100; ++i) {
    wgs84.push_back(LonLat{-80.19 + 0.0003 * i, 25.77 + 0.0002 * i});
  }
  std::vector<CityPoint> batched(wgs84.size());
  ASSERT_TRUE(frame->ToCity(wgs84, absl::MakeSpan(batched)).ok());
  for (size_t i = 0; i < wgs84.size(); ++i) {
    absl::StatusOr<CityPoint> single = frame->ToCity(wgs84[i]);
    ASSERT_TRUE(single.ok()) << i;
    EXPECT_EQ(single->x_m, batched[i].x_m) << i;
    EXPECT_EQ(single->y_m, batched[i].y_m) << i;
  }
  std::vector<LonLat> back(batched.size());
  ASSERT_TRUE(frame->ToWgs84(batched, absl::MakeSpan(back)).ok());
  for (size_t i = 0; i < wgs84.size(); ++i) {
    EXPECT_LT(DistanceM(back[i], wgs84[i]), 10e-6) << i;
  }
}

TEST(CityFrameTest, EmptyBatchIsOk) {
  std::unique_ptr<CityFrame> frame = MakeFrame("ATX");
  ASSERT_NE(frame, nullptr);
  EXPECT_TRUE(frame->ToCity({}, {}).ok());
  EXPECT_TRUE(frame->ToWgs84({}, {}).ok());
}

TEST(CityFrameTest, RejectsNonFiniteInputAndMismatchedSizes) {
  std::unique_ptr<CityFrame> frame = MakeFrame("PIT");
  ASSERT_NE(frame, nullptr);
  EXPECT_EQ(frame->ToCity(LonLat{NAN, 40.0}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(frame->ToWgs84(CityPoint{0.0, INFINITY}).status().code(),
            absl::StatusCode::kInvalidArgument);
  std::vector<LonLat> two(2, LonLat{-80.0, 40.4});
  std::vector<CityPoint> one(1);
  EXPECT_EQ(frame->ToCity(two, absl::MakeSpan(one)).code(), absl::StatusCode::kInvalidArgument);
}

TEST(CityFrameTest, PointsProjCannotConvertGiveAnError) {
  std::unique_ptr<CityFrame> frame = MakeFrame("PIT");
  ASSERT_NE(frame, nullptr);
  // A latitude beyond the pole is outside every projection.
  absl::StatusOr<CityPoint> city = frame->ToCity(LonLat{-80.0, 95.0});
  EXPECT_FALSE(city.ok());
  EXPECT_THAT(std::string(city.status().message()), testing::HasSubstr("PIT"));
}

TEST(CityFrameTest, CreatesFramesFromCustomUtmParameters) {
  // Vaduz in UTM zone 32: for extracts outside the AV2 cities (the OSM benchmark).
  const CityFrameParams vaduz{"VDZ", "vaduz", 47.14, 9.52, 32, 0.0, 0.0};
  absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create(vaduz);
  ASSERT_TRUE(frame.ok()) << frame.status();
  absl::StatusOr<CityPoint> utm = (*frame)->ToCity(LonLat{9.0, 0.0});
  ASSERT_TRUE(utm.ok()) << utm.status();
  // Zone 32's central meridian (9 E) on the equator is the false easting, 500 km.
  EXPECT_NEAR(utm->x_m, 500'000.0, 1e-6);
  EXPECT_NEAR(utm->y_m, 0.0, 1e-6);
  EXPECT_EQ(CityFrame::Create(CityFrameParams{"BAD", "bad", 0, 0, 61, 0, 0}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(CityFrameTest, FrameKeepsItsOwnCopyOfTheNames) {
  std::unique_ptr<CityFrame> frame;
  {
    CityFrameParams params{std::string("region-") + "vaduz", "", 47.14, 9.52, 32, 0.0, 0.0};
    absl::StatusOr<std::unique_ptr<CityFrame>> created = CityFrame::Create(params);
    ASSERT_TRUE(created.ok()) << created.status();
    frame = *std::move(created);
    params.code.assign(params.code.size(), 'x');  // the caller's strings may change or go
  }
  EXPECT_EQ(frame->Params().code, "region-vaduz");
  EXPECT_EQ(frame->Params().city_name, "");
}

// PROJ's own grid factors for a UTM-north zone, the reference for ToCity's probe-based ones.
GridFactors ProjFactors(int utm_zone, LonLat point) {
  PJ_CONTEXT* context = proj_context_create();
  PJ* utm = proj_create(context,
                        ("+proj=utm +zone=" + std::to_string(utm_zone) + " +ellps=WGS84").c_str());
  EXPECT_NE(utm, nullptr);
  const PJ_FACTORS factors = proj_factors(
      utm, proj_coord(point.lon_deg * M_PI / 180.0, point.lat_deg * M_PI / 180.0, 0.0, 0.0));
  EXPECT_EQ(proj_errno(utm), 0);
  proj_destroy(utm);
  proj_context_destroy(context);
  return GridFactors{factors.meridian_convergence, factors.parallel_scale};
}

TEST(CityFrameTest, GridFactorsEqualProjFactors) {
  for (const CityFrameParams& params : Av2CityFrames()) {
    std::unique_ptr<CityFrame> frame = MakeFrame(params.code);
    ASSERT_NE(frame, nullptr);
    std::vector<LonLat> points;
    for (const double d_deg : {-0.3, 0.0, 0.2}) {
      points.push_back(LonLat{params.origin_lon_deg + d_deg, params.origin_lat_deg - d_deg / 2});
    }
    std::vector<CityPoint> city(points.size());
    std::vector<GridFactors> factors(points.size());
    ASSERT_TRUE(frame->ToCity(points, absl::MakeSpan(city), absl::MakeSpan(factors)).ok());
    for (size_t i = 0; i < points.size(); ++i) {
      const GridFactors expected = ProjFactors(params.utm_zone, points[i]);
      EXPECT_NEAR(factors[i].convergence_rad, expected.convergence_rad, 1e-8) << params.code << i;
      EXPECT_NEAR(factors[i].scale, expected.scale, 1e-8) << params.code << i;
      // The positions are those of the plain conversion.
      const CityPoint single = *frame->ToCity(points[i]);
      EXPECT_EQ(city[i].x_m, single.x_m) << params.code << i;
      EXPECT_EQ(city[i].y_m, single.y_m) << params.code << i;
    }
  }
}

TEST(CityFrameTest, GridConvergenceIsZeroOnTheCentralMeridianAndPositiveEastOfIt) {
  std::unique_ptr<CityFrame> frame = MakeFrame("PIT");  // zone 17: central meridian 81 W
  ASSERT_NE(frame, nullptr);
  const std::vector<LonLat> points = {{-81.0, 40.44}, {-80.0, 40.44}, {-82.0, 40.44}};
  std::vector<CityPoint> city(points.size());
  std::vector<GridFactors> factors(points.size());
  ASSERT_TRUE(frame->ToCity(points, absl::MakeSpan(city), absl::MakeSpan(factors)).ok());
  EXPECT_NEAR(factors[0].convergence_rad, 0.0, 1e-9);
  EXPECT_NEAR(factors[0].scale, 0.9996, 1e-9) << "UTM's scale on the central meridian";
  // About (lon - lon0) sin(lat): 0.0113 rad one degree away.
  EXPECT_NEAR(factors[1].convergence_rad, M_PI / 180.0 * std::sin(40.44 * M_PI / 180.0), 2e-4);
  EXPECT_NEAR(factors[2].convergence_rad, -factors[1].convergence_rad, 1e-6);
  EXPECT_GT(factors[1].scale, factors[0].scale);
}

TEST(CityFrameTest, GridFactorsTurnAnEnuDirectionIntoTheCityFrame) {
  // A 1 m step towards ENU angle 0.7 rad, laid out on the ellipsoid with the local radii of
  // curvature, arrives in the city frame at the angle 0.7 + convergence and scale metres long.
  std::unique_ptr<CityFrame> frame = MakeFrame("WDC");
  ASSERT_NE(frame, nullptr);
  const LonLat start{-77.2, 38.95};
  constexpr double kA = 6'378'137.0, kE2 = 0.0066943799901413165;
  const double lat_rad = start.lat_deg * M_PI / 180.0;
  const double w = 1.0 - kE2 * std::sin(lat_rad) * std::sin(lat_rad);
  const double meridional_m = kA * (1.0 - kE2) / std::pow(w, 1.5);
  const double prime_vertical_m = kA / std::sqrt(w);
  const double heading_rad = 0.7;
  const LonLat end{
      start.lon_deg + std::cos(heading_rad) / (prime_vertical_m * std::cos(lat_rad)) * 180.0 / M_PI,
      start.lat_deg + std::sin(heading_rad) / meridional_m * 180.0 / M_PI};
  std::vector<CityPoint> city(1);
  std::vector<GridFactors> factors(1);
  ASSERT_TRUE(frame->ToCity({start}, absl::MakeSpan(city), absl::MakeSpan(factors)).ok());
  const CityPoint city_end = *frame->ToCity(end);
  const double dx = city_end.x_m - city[0].x_m, dy = city_end.y_m - city[0].y_m;
  EXPECT_NEAR(std::atan2(dy, dx), heading_rad + factors[0].convergence_rad, 1e-6);
  EXPECT_NEAR(std::hypot(dx, dy), factors[0].scale, 1e-6);
  EXPECT_GT(std::abs(factors[0].convergence_rad), 1e-3) << "the test must see the correction";
}

TEST(CityFrameTest, GridFactorsRejectMismatchedSizesAndUnconvertiblePoints) {
  std::unique_ptr<CityFrame> frame = MakeFrame("PIT");
  ASSERT_NE(frame, nullptr);
  std::vector<LonLat> two(2, LonLat{-80.0, 40.4});
  std::vector<CityPoint> city(2);
  std::vector<GridFactors> one(1);
  EXPECT_EQ(frame->ToCity(two, absl::MakeSpan(city), absl::MakeSpan(one)).code(),
            absl::StatusCode::kInvalidArgument);
  std::vector<GridFactors> factors(2);
  two[1].lat_deg = 95.0;
  EXPECT_FALSE(frame->ToCity(two, absl::MakeSpan(city), absl::MakeSpan(factors)).ok());
  EXPECT_TRUE(frame->ToCity({}, {}, {}).ok());
}

TEST(CityFrameTest, FramesOnSeparateThreadsConvertIndependently) {
  // Each thread owns its CityFrame (the documented rule); results must not depend on the thread.
  std::unique_ptr<CityFrame> reference = MakeFrame("WDC");
  ASSERT_NE(reference, nullptr);
  const LonLat point{-77.02, 38.9};
  const CityPoint expected = *reference->ToCity(point);
  std::vector<CityPoint> results(4);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < results.size(); ++t) {
    threads.emplace_back([&results, t, point] {
      absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create("WDC");
      if (!frame.ok()) return;
      for (int i = 0; i < 1000; ++i) results[t] = *(*frame)->ToCity(point);
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (size_t t = 0; t < results.size(); ++t) {
    EXPECT_EQ(results[t].x_m, expected.x_m) << "thread " << t;
    EXPECT_EQ(results[t].y_m, expected.y_m) << "thread " << t;
  }
}

}  // namespace
}  // namespace hivt::geo
