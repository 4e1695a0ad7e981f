#include "map/region_area.h"

#include <cmath>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"

namespace hivt::map {
namespace {

using ::testing::HasSubstr;

std::string MessageOf(const absl::Status& status) { return std::string(status.message()); }

TEST(RegionNameTest, TheSixAv2CodesAreRegionNames) {
  for (const char* code : {"ATX", "DTW", "MIA", "PAO", "PIT", "WDC"}) {
    EXPECT_TRUE(ValidateRegionName(code, "name").ok()) << code;
  }
}

TEST(RegionNameTest, AnAv2CodeOrCityNameInAnotherCaseIsRefusedWithTheCodeToUse) {
  for (const char* name : {"pit", "Pit", "pittsburgh", "Pittsburgh", "palo-alto"}) {
    const absl::Status status = ValidateRegionName(name, "regions[2].name");
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(MessageOf(status), HasSubstr("regions[2].name: ")) << name;
    EXPECT_THAT(MessageOf(status), HasSubstr("spells the AV2 city")) << name;
  }
  EXPECT_THAT(MessageOf(ValidateRegionName("pittsburgh", "name")), HasSubstr("\"PIT\""));
}

TEST(RegionNameTest, LowerCaseNamesWithDotsUnderscoresAndDashesAreRegionNames) {
  for (const std::string& name :
       std::vector<std::string>{"liechtenstein", "a.b_c-1", "0", "z", std::string(63, 'a')}) {
    EXPECT_TRUE(ValidateRegionName(name, "name").ok()) << name;
  }
}

TEST(RegionNameTest, MalformedNamesAreRefusedNamingTheField) {
  for (const std::string& name : std::vector<std::string>{
           "", "-x", ".x", "A", "Liechtenstein", std::string(64, 'a'), "a/b", "a b", "\xc3\xbc"}) {
    const absl::Status status = ValidateRegionName(name, "scenes[0].region");
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << "\"" << name << "\"";
    EXPECT_THAT(MessageOf(status), HasSubstr("scenes[0].region: ")) << name;
    EXPECT_THAT(MessageOf(status), HasSubstr("is not a region name")) << name;
  }
}

TEST(ConvexHullAreaTest, ASquareWithInteriorPointsGivesItsFourCornersCounterClockwise) {
  const std::vector<geo::LonLat> points = {{1.0, 1.0}, {0.0, 0.0}, {2.0, 2.0}, {0.5, 1.5},
                                           {0.0, 2.0}, {2.0, 0.0}, {1.0, 0.0}, {1.5, 0.5}};
  absl::StatusOr<RegionArea> area = ConvexHullArea(points);
  ASSERT_TRUE(area.ok()) << area.status();
  ASSERT_EQ(area->polygon.size(), 4u) << "interior and edge points are not vertices";
  double twice_signed = 0.0;
  for (size_t i = 0, j = 3; i < 4; j = i++) {
    twice_signed += area->polygon[j].lon_deg * area->polygon[i].lat_deg -
                    area->polygon[i].lon_deg * area->polygon[j].lat_deg;
  }
  EXPECT_GT(twice_signed, 0.0) << "counter-clockwise";
  EXPECT_DOUBLE_EQ(area->SquareDegrees(), 4.0);
  EXPECT_EQ(area->box.min_lon_deg, 0.0);
  EXPECT_EQ(area->box.min_lat_deg, 0.0);
  EXPECT_EQ(area->box.max_lon_deg, 2.0);
  EXPECT_EQ(area->box.max_lat_deg, 2.0);
}

TEST(ConvexHullAreaTest, PointsOnOneLineSpanNoAreaAndAreAnError) {
  const std::vector<geo::LonLat> collinear = {{0.0, 0.0}, {1.0, 1.0}, {2.0, 2.0}, {3.0, 3.0}};
  EXPECT_EQ(ConvexHullArea(collinear).status().code(), absl::StatusCode::kInvalidArgument);
  const std::vector<geo::LonLat> one_point_twice = {{5.0, 5.0}, {5.0, 5.0}, {5.0, 5.0}};
  EXPECT_EQ(ConvexHullArea(one_point_twice).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ConvexHullAreaTest, NoPointsAtAllAreAnError) {
  EXPECT_EQ(ConvexHullArea({}).status().code(), absl::StatusCode::kInvalidArgument);
  const std::vector<geo::LonLat> one = {{1.0, 2.0}};
  EXPECT_EQ(ConvexHullArea(one).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ConvexHullAreaTest, AHullOfMoreThanTheMostPointsIsDecimatedAndStillHoldsNearlyAll) {
  std::vector<geo::LonLat> circle;
  constexpr int kPoints = 5000;
  for (int i = 0; i < kPoints; ++i) {
    const double angle = 2 * M_PI * i / kPoints;
    circle.push_back({9.5 + 0.1 * std::cos(angle), 47.1 + 0.1 * std::sin(angle)});
  }
  absl::StatusOr<RegionArea> area = ConvexHullArea(circle);
  ASSERT_TRUE(area.ok()) << area.status();
  EXPECT_LE(area->polygon.size(), kMaxAreaPoints);
  EXPECT_GT(area->polygon.size(), kMaxAreaPoints / 2) << "decimated no more than needed";
  EXPECT_NEAR(area->SquareDegrees(), M_PI * 0.01, 1e-4);
  EXPECT_TRUE(area->Contains({9.5, 47.1}));
  EXPECT_TRUE(area->Contains({9.5 + 0.0999, 47.1}));
}

TEST(RegionAreaTest, ContainsPointsInsideAndOnTheRingButNotOutside) {
  // A triangle, so that one edge is neither horizontal nor vertical.
  RegionArea area;
  area.polygon = {{0.0, 0.0}, {4.0, 0.0}, {0.0, 4.0}};
  area.box = LonLatBox{0.0, 0.0, 4.0, 4.0};
  EXPECT_TRUE(area.Contains({1.0, 1.0}));
  EXPECT_TRUE(area.Contains({2.0, 0.0})) << "on the bottom edge";
  EXPECT_TRUE(area.Contains({0.0, 3.0})) << "on the left edge";
  EXPECT_TRUE(area.Contains({2.0, 2.0})) << "on the slanted edge";
  EXPECT_TRUE(area.Contains({4.0, 0.0})) << "a vertex";
  EXPECT_FALSE(area.Contains({3.0, 3.0})) << "inside the box, outside the triangle";
  EXPECT_FALSE(area.Contains({5.0, 1.0})) << "outside the box";
  EXPECT_FALSE(area.Contains({-0.001, 1.0})) << "outside the box";
}

TEST(RegionAreaTest, TheAreaOfABoxHoldsItsEdgesAndNothingBeyond) {
  const RegionArea area = AreaOfBox(LonLatBox{-80.0, 40.0, -79.5, 40.5});
  EXPECT_EQ(area.polygon.size(), 4u);
  EXPECT_DOUBLE_EQ(area.SquareDegrees(), 0.25);
  EXPECT_TRUE(area.Contains({-79.75, 40.25}));
  EXPECT_TRUE(area.Contains({-80.0, 40.25}));
  EXPECT_TRUE(area.Contains({-79.5, 40.5}));
  EXPECT_FALSE(area.Contains({-79.4999, 40.25}));
  EXPECT_FALSE(area.Contains({-79.75, 39.9999}));
}

TEST(ReadOsmFileBoundsTest, ReadsTheBoundsAnXmlFileStates) {
  absl::StatusOr<std::optional<LonLatBox>> bounds =
      ReadOsmFileBounds(SourceDir() / "data/osm/pit_bloomfield.navmap.osm");
  ASSERT_TRUE(bounds.ok()) << bounds.status();
  ASSERT_TRUE(bounds->has_value());
  EXPECT_NEAR((*bounds)->min_lon_deg, -79.9590815, 1e-7);
  EXPECT_NEAR((*bounds)->min_lat_deg, 40.4588319, 1e-7);
  EXPECT_NEAR((*bounds)->max_lon_deg, -79.9452743, 1e-7);
  EXPECT_NEAR((*bounds)->max_lat_deg, 40.4672439, 1e-7);
}

TEST(ReadOsmFileBoundsTest, AMissingFileIsNotFound) {
  EXPECT_EQ(ReadOsmFileBounds("/nonexistent/region.osm.pbf").status().code(),
            absl::StatusCode::kNotFound);
}

RegionLocator::Entry BoxEntry(std::string name, LonLatBox box) {
  return RegionLocator::Entry{std::move(name), AreaOfBox(box)};
}

TEST(RegionLocatorTest, OfNestedRegionsTheSmallerOneWins) {
  // Listed largest first, so that the order given is not the answer.
  const RegionLocator locator(
      {BoxEntry("country", {9.0, 47.0, 10.0, 47.5}), BoxEntry("town", {9.5, 47.1, 9.6, 47.2})});
  EXPECT_EQ(locator.Find({9.55, 47.15}), "town");
  EXPECT_EQ(locator.Find({9.2, 47.3}), "country");
}

TEST(RegionLocatorTest, DisjointRegionsEachAnswerForTheirOwnPoints) {
  const RegionLocator locator(
      {BoxEntry("west", {-80.0, 40.4, -79.9, 40.5}), BoxEntry("east", {-79.8, 40.4, -79.7, 40.5})});
  EXPECT_EQ(locator.Find({-79.95, 40.45}), "west");
  EXPECT_EQ(locator.Find({-79.75, 40.45}), "east");
  EXPECT_EQ(locator.Find({-79.85, 40.45}), std::nullopt) << "between the two";
}

TEST(RegionLocatorTest, APointInNoRegionFindsNone) {
  const RegionLocator locator({BoxEntry("vaduz", {9.5, 47.1, 9.6, 47.2})});
  EXPECT_EQ(locator.Find({9.55, 47.25}), std::nullopt) << "same cell, outside the box";
  EXPECT_EQ(locator.Find({20.0, 50.0}), std::nullopt) << "a cell no region touches";
  EXPECT_EQ(RegionLocator().Find({9.55, 47.15}), std::nullopt) << "no regions at all";
}

TEST(RegionLocatorTest, ARegionSpanningSeveralCellsIsFoundInEachOfThem) {
  const RegionLocator locator({BoxEntry("wide", {5.5, 45.5, 8.0, 47.0})});
  for (double lon : {5.6, 6.5, 7.0, 7.9}) {
    for (double lat : {45.6, 46.0, 46.5, 46.9}) {
      EXPECT_EQ(locator.Find({lon, lat}), "wide") << lon << ", " << lat;
    }
  }
  EXPECT_EQ(locator.Find({8.0, 47.0}), "wide") << "its corner, alone in the cell (8, 47)";
  EXPECT_EQ(locator.Find({8.0, 46.5}), "wide") << "its east edge, in the cell (8, 46)";
}

TEST(RegionLocatorTest, NegativeLongitudesAndLatitudesFindTheirRegion) {
  // South and west of zero: a floor, not a truncation, picks the cell.
  const RegionLocator locator({BoxEntry("santiago", {-70.8, -33.6, -70.4, -33.3}),
                               BoxEntry("null_island", {-0.5, -0.5, 0.5, 0.5})});
  EXPECT_EQ(locator.Find({-70.6, -33.45}), "santiago");
  EXPECT_EQ(locator.Find({-70.6, -32.45}), std::nullopt);
  EXPECT_EQ(locator.Find({-0.25, -0.25}), "null_island");
  EXPECT_EQ(locator.Find({0.25, -0.25}), "null_island");
  EXPECT_EQ(locator.Find({-0.25, 0.25}), "null_island");
  EXPECT_EQ(locator.Find({0.25, 0.25}), "null_island");
}

TEST(RegionLocatorTest, AHullRegionAnswersOnlyInsideItsPolygonNotItsWholeBox) {
  absl::StatusOr<RegionArea> triangle =
      ConvexHullArea(std::vector<geo::LonLat>{{10.0, 50.0}, {11.0, 50.0}, {10.0, 51.0}});
  ASSERT_TRUE(triangle.ok());
  const RegionLocator locator(
      {BoxEntry("around", {9.0, 49.0, 12.0, 52.0}), RegionLocator::Entry{"triangle", *triangle}});
  EXPECT_EQ(locator.Find({10.2, 50.2}), "triangle");
  EXPECT_EQ(locator.Find({10.8, 50.8}), "around") << "in the triangle's box, not in it";
}

}  // namespace
}  // namespace hivt::map
