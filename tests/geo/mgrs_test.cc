// Tests for geo/mgrs: MGRS references against GeographicLib's GeoConvert, malformed references,
// and the Autoware test map, whose local_x/local_y are UTM 54 minus the corner of square 54SVE.
#include "geo/mgrs.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "geo/city_frame.h"
#include "geo/geo_test_util.h"

namespace hivt::geo {
namespace {

struct Reference {
  const char* mgrs;
  int zone;
  bool northern;
  double easting_m;   // south-west corner
  double northing_m;  // UTM north: GeoConvert's southern northings minus 10,000 km
  double cell_size_m;
};

// GeoConvert -u (GeographicLib 2.1) gives each cell's centre; these are the centres minus half a
// cell. They cover both hemispheres, the equator, band edges (U/V at 56 N, L/M at 8 S: the same
// square named with either band), zone edges (31/32 at 6 E), bands C and X, and 0-5 digits.
constexpr Reference kReferences[] = {
    {"54SVE", 54, true, 400000.0, 3900000.0, 100000},
    {"54SVE07", 54, true, 400000.0, 3970000.0, 10000},
    {"54SVE037737", 54, true, 403700.0, 3973700.0, 100},
    {"4QFJ12345678", 4, true, 612340.0, 2356780.0, 10},
    {"4QFJ1234567890", 4, true, 612345.0, 2367890.0, 1},
    {"18TWL8040", 18, true, 580000.0, 4540000.0, 1000},
    {"32UNH", 32, true, 500000.0, 6200000.0, 100000},
    {"32VNH", 32, true, 500000.0, 6200000.0, 100000},
    {"32UNH3118406081", 32, true, 531184.0, 6206081.0, 1},
    {"32VNH3118206303", 32, true, 531182.0, 6206303.0, 1},
    {"31UGP2159576222", 31, true, 721595.0, 5376222.0, 1},
    {"32UKU7840476222", 32, true, 278404.0, 5376222.0, 1},
    {"31NAA", 31, true, 100000.0, 0.0, 100000},
    {"36NWF0000000011", 36, true, 500000.0, 11.0, 1},
    {"36MWE0000099988", 36, false, 500000.0, -12.0, 1},
    {"56HLH3490052288", 56, false, 334900.0, -3747712.0, 1},
    {"19FEV4500027239", 19, false, 545000.0, -6072761.0, 1},
    {"25LBM", 25, false, 200000.0, -900000.0, 100000},
    {"25MBM", 25, false, 200000.0, -900000.0, 100000},
    {"25LBM7955815155", 25, false, 279558.0, -884845.0, 1},
    {"25MBM7955815177", 25, false, 279558.0, -884823.0, 1},
    {"1CEM0970219488", 1, false, 509702.0, -8880512.0, 1},
    {"60XWU0000026977", 60, true, 500000.0, 9326977.0, 1},
    {"27WVM5613708467", 27, true, 456137.0, 7108467.0, 1},
};

TEST(MgrsTest, ReferencesGiveGeoConvertsCells) {
  for (const Reference& reference : kReferences) {
    absl::StatusOr<MgrsCell> cell = MgrsToUtm(reference.mgrs);
    ASSERT_TRUE(cell.ok()) << cell.status();
    EXPECT_EQ(cell->utm_zone, reference.zone) << reference.mgrs;
    EXPECT_EQ(cell->northern_hemisphere, reference.northern) << reference.mgrs;
    // Whole metres: the digits are exact, so the corners are too.
    EXPECT_EQ(cell->easting_m, reference.easting_m) << reference.mgrs;
    EXPECT_EQ(cell->northing_m, reference.northing_m) << reference.mgrs;
    EXPECT_EQ(cell->cell_size_m, reference.cell_size_m) << reference.mgrs;
  }
}

TEST(MgrsTest, EachPrecisionNamesTheCellThatHoldsThePoint) {
  // A point 3774.48 m east and 73745.24 m north of the corner of 54SVE.
  const std::string east = "03774", north = "73745";
  for (size_t digits = 0; digits <= 5; ++digits) {
    const std::string mgrs = "54SVE" + east.substr(0, digits) + north.substr(0, digits);
    absl::StatusOr<MgrsCell> cell = MgrsToUtm(mgrs);
    ASSERT_TRUE(cell.ok()) << cell.status();
    const double size_m = 100'000.0 / std::pow(10.0, static_cast<double>(digits));
    EXPECT_EQ(cell->cell_size_m, size_m) << mgrs;
    EXPECT_EQ(cell->easting_m, 400'000.0 + std::floor(3774.48 / size_m) * size_m) << mgrs;
    EXPECT_EQ(cell->northing_m, 3'900'000.0 + std::floor(73745.24 / size_m) * size_m) << mgrs;
  }
}

TEST(MgrsTest, AcceptsLowerCaseSpacesAndALeadingZero) {
  const MgrsCell expected = *MgrsToUtm("54SVE037737");
  for (const char* spelling : {"54sve037737", " 54S VE 037 737 ", "54 s v e 037737"}) {
    absl::StatusOr<MgrsCell> cell = MgrsToUtm(spelling);
    ASSERT_TRUE(cell.ok()) << spelling << ": " << cell.status();
    EXPECT_EQ(cell->easting_m, expected.easting_m) << spelling;
    EXPECT_EQ(cell->northing_m, expected.northing_m) << spelling;
  }
  EXPECT_EQ(MgrsToUtm("04QFJ12345678")->easting_m, 612340.0);
}

TEST(MgrsTest, CornersInBothHemispheresHaveGeoConvertsLatLon) {
  // GeoConvert -p 9 of "54n 400000 3900000" and "56s 300000 6200000".
  struct Corner {
    const char* mgrs = nullptr;
    LonLat expected;
  };
  for (const Corner& corner : {Corner{"54SVE", {139.90095918762850, 35.23808753540767}},
                               Corner{"56HLH", {150.82622923843005, -34.32200505219241}}}) {
    absl::StatusOr<LonLat> lonlat = MgrsToLonLat(corner.mgrs);
    ASSERT_TRUE(lonlat.ok()) << lonlat.status();
    EXPECT_LT(DistanceM(*lonlat, corner.expected), 1e-6) << corner.mgrs;
  }
}

TEST(MgrsTest, FrameHasTheCornerAsOrigin) {
  absl::StatusOr<CityFrameParams> params = MgrsFrame("56HLH");
  ASSERT_TRUE(params.ok()) << params.status();
  EXPECT_EQ(params->code, "56HLH");
  EXPECT_EQ(params->city_name, "");
  EXPECT_EQ(params->utm_zone, 56);
  EXPECT_EQ(params->origin_easting_m, 300'000.0);
  EXPECT_EQ(params->origin_northing_m, -3'800'000.0);
  absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create(*params);
  ASSERT_TRUE(frame.ok()) << frame.status();
  absl::StatusOr<CityPoint> origin =
      (*frame)->ToCity(LonLat{params->origin_lon_deg, params->origin_lat_deg});
  ASSERT_TRUE(origin.ok()) << origin.status();
  EXPECT_LT(std::hypot(origin->x_m, origin->y_m), 1e-6);
}

TEST(MgrsTest, MalformedReferencesAreInvalidArgumentsThatSayWhatIsWrong) {
  struct Malformed {
    const char* mgrs;
    const char* says;
  };
  const Malformed cases[] = {
      {"", "bad zone"},
      {"SVE", "bad zone"},
      {"0SVE", "bad zone"},
      {"61SVE", "bad zone"},
      {"154SVE", "bad zone"},
      {"54", "too short"},
      {"54SV", "too short"},
      {"54IVE", "bad latitude band 'I'"},
      {"54OVE", "bad latitude band 'O'"},
      {"54YVE", "bad latitude band 'Y'"},
      {"54SAE", "column letter 'A': zone 54 uses STUVWXYZ"},
      {"53SVE", "column letter 'V': zone 53 uses JKLMNPQR"},
      {"54SVW", "row letter 'W'"},
      {"54SVI", "row letter 'I'"},
      {"54SVE03773", "odd digit count 5"},
      {"54SVE0", "odd digit count 1"},
      {"54SVE037737373737", "12 digits: at most 5 each"},
      {"54SVE03x737", "expected only digits"},
      {"54SVE-37737", "expected only digits"},
      // GeoConvert: "Block VM not in zone/band 54S" and the like.
      {"54SVM", "square (easting 400000, northing 4600000 m) not in band S of zone 54"},
      {"32UNJ", "not in band U"},
      {"32VNG", "not in band V"},
      {"1CAA", "not in band C"},
  };
  for (const Malformed& c : cases) {
    absl::StatusOr<MgrsCell> cell = MgrsToUtm(c.mgrs);
    ASSERT_FALSE(cell.ok()) << c.mgrs;
    EXPECT_EQ(cell.status().code(), absl::StatusCode::kInvalidArgument) << c.mgrs;
    EXPECT_THAT(std::string(cell.status().message()),
                testing::HasSubstr(std::string("MGRS \"") + c.mgrs + "\""));
    EXPECT_THAT(std::string(cell.status().message()), testing::HasSubstr(c.says)) << c.mgrs;
    EXPECT_EQ(MgrsToLonLat(c.mgrs).status().code(), absl::StatusCode::kInvalidArgument) << c.mgrs;
    EXPECT_EQ(MgrsFrame(c.mgrs).status().code(), absl::StatusCode::kInvalidArgument) << c.mgrs;
  }
}

TEST(MgrsTest, ACellOutsideItsBandIsRejectedWhereItsSquareIsNot) {
  // Square 32UNH straddles 56 N; its cells at the top lie in band V only.
  EXPECT_TRUE(MgrsToUtm("32UNH0000").ok());
  absl::StatusOr<MgrsCell> top = MgrsToUtm("32UNH0099");
  ASSERT_FALSE(top.ok());
  EXPECT_THAT(std::string(top.status().message()), testing::HasSubstr("cell"));
  EXPECT_TRUE(MgrsToUtm("32VNH0099").ok());
}

// One node of an Autoware Lanelet2 map.
struct MapNode {
  std::string id;
  LonLat wgs84;
  CityPoint local;
  std::string mgrs_code;
};

// The nodes of an OSM file written one element a line, as Autoware's maps are. Each node's
// lat/lon come from its <node> line and its local_x/local_y/mgrs_code from the <tag> lines up
// to </node>.
std::vector<MapNode> ReadMapNodes(const std::filesystem::path& path) {
  static const std::regex kNode(
      R"re(<node\b[^>]*\bid="([^"]*)"[^>]*\blat="([^"]*)"[^>]*\blon="([^"]*)")re");
  static const std::regex kTag(R"re(<tag\b[^>]*\bk="([^"]*)"[^>]*\bv="([^"]*)")re");
  std::ifstream in(path);
  std::vector<MapNode> nodes;
  std::map<std::string, std::string> tags;
  bool in_node = false;
  std::smatch match;
  auto finish = [&] {
    if (!tags.count("local_x") || !tags.count("local_y")) {
      ADD_FAILURE() << path << ": node " << nodes.back().id << " has no local_x/local_y";
      nodes.pop_back();
    } else {
      nodes.back().local = CityPoint{std::stod(tags["local_x"]), std::stod(tags["local_y"])};
      nodes.back().mgrs_code = tags["mgrs_code"];
    }
    tags.clear();
    in_node = false;
  };
  for (std::string line; std::getline(in, line);) {
    if (std::regex_search(line, match, kNode)) {
      nodes.push_back(MapNode{match[1], LonLat{std::stod(match[3]), std::stod(match[2])}, {}, ""});
      in_node = true;
      if (line.find("/>") != std::string::npos) finish();  // a node without tags
    } else if (in_node && std::regex_search(line, match, kTag)) {
      tags[match[1]] = match[2];
    } else if (in_node && line.find("</node>") != std::string::npos) {
      finish();
    }
  }
  return nodes;
}

TEST(MgrsTest, AutowareTestMapLocalCoordinatesAreUtmMinusTheSquaresCorner) {
  const std::filesystem::path path = SharedPath("data/lanelet2/autoware_test_map.osm");
  HIVT_SKIP_IF_MISSING(path);
  const std::vector<MapNode> nodes = ReadMapNodes(path);
  ASSERT_EQ(nodes.size(), 750u) << path;

  absl::StatusOr<CityFrameParams> params = MgrsFrame("54SVE");
  ASSERT_TRUE(params.ok()) << params.status();
  absl::StatusOr<std::unique_ptr<CityFrame>> frame = CityFrame::Create(*params);
  ASSERT_TRUE(frame.ok()) << frame.status();
  std::vector<LonLat> wgs84;
  wgs84.reserve(nodes.size());
  for (const MapNode& node : nodes) wgs84.push_back(node.wgs84);
  std::vector<CityPoint> local(wgs84.size());
  ASSERT_TRUE((*frame)->ToCity(wgs84, absl::MakeSpan(local)).ok());
  double max_error_m = 0.0;
  for (size_t i = 0; i < nodes.size(); ++i) {
    const double error_m = DistanceM(local[i], nodes[i].local);
    max_error_m = std::max(max_error_m, error_m);
    // The tags have 0.1 mm; the file's lat/lon were computed from them (the error is ~1e-8 m).
    EXPECT_LT(error_m, 1e-4) << "node " << nodes[i].id;
    // Each node's mgrs_code names the 100 m cell it lies in.
    absl::StatusOr<MgrsCell> cell = MgrsToUtm(nodes[i].mgrs_code);
    ASSERT_TRUE(cell.ok()) << "node " << nodes[i].id << ": " << cell.status();
    const double easting_m = params->origin_easting_m + local[i].x_m;
    const double northing_m = params->origin_northing_m + local[i].y_m;
    EXPECT_GE(easting_m, cell->easting_m) << "node " << nodes[i].id;
    EXPECT_LT(easting_m, cell->easting_m + cell->cell_size_m) << "node " << nodes[i].id;
    EXPECT_GE(northing_m, cell->northing_m) << "node " << nodes[i].id;
    EXPECT_LT(northing_m, cell->northing_m + cell->cell_size_m) << "node " << nodes[i].id;
  }
  RecordProperty("max_error_m", std::to_string(max_error_m));
  std::cout << "Autoware test map: " << nodes.size() << " nodes, max |UTM - corner - local| "
            << max_error_m << " m\n";
}

}  // namespace
}  // namespace hivt::geo
