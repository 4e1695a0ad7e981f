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

#include "common/paths.h"

namespace hivt::geo {
namespace {

// Metres per degree of latitude (and of longitude at the equator), close enough for tolerances.
constexpr double kMetresPerDegree = 111'320.0;

struct TestPoint {
  std::string code;
  std::string city_name;
  CityPoint city;
  LonLat wgs84;
};

// Skips (with the path) when the shared data are absent; the embedded frames work without them.
#define HIVT_SKIP_IF_MISSING(path) \
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data absent: " << (path)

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

double DistanceM(CityPoint a, CityPoint b) { return std::hypot(a.x_m - b.x_m, a.y_m - b.y_m); }

double DistanceM(LonLat a, LonLat b) {
  const double east_m =
      (a.lon_deg - b.lon_deg) * kMetresPerDegree * std::cos(a.lat_deg * M_PI / 180.0);
  const double north_m = (a.lat_deg - b.lat_deg) * kMetresPerDegree;
  return std::hypot(east_m, north_m);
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
