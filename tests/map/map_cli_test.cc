// The hivt-map binary (tools/map): build writes a store that info describes and the region cache
// serves; frame prints a regions entry whose frame the server accepts; lanelet2 writes the
// conversion of tools/map/lanelet2_from_av2; exit 2 on usage errors.
#include <filesystem>
#include <string>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/config_reader.h"
#include "common/paths.h"
#include "geo/city_frame.h"
#include "map/hd_map_loader.h"
#include "map/lanelet2_from_av2.h"
#include "map/tiled_lane_store.h"
#include "support/binary_test.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class MapCliTest : public testing::BinaryTest {
 protected:
  MapCliTest() : BinaryTest(HIVT_MAP_BINARY, "hivt_map_cli") {}

  const fs::path osm_ = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";
  // A motion-forecasting log map of Austin: its name does not give the city.
  const fs::path av2_map_ = SourceDir() /
                            "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151/"
                            "log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151.json";
};

TEST_F(MapCliTest, BuildWritesAStoreThatInfoDescribes) {
  const fs::path store = dir_ / "bloomfield";
  ASSERT_EQ(Run(absl::StrCat("build --osm '", osm_.string(), "' --out '", store.string(),
                             "' --utm-zone 17 --origin-lat 40.463 --origin-lon -79.952 "
                             "--name bloomfield --tile-size-m 500")),
            0)
      << Stderr();
  EXPECT_THAT(Stdout(), HasSubstr("region        bloomfield"));
  absl::StatusOr<map::TiledLaneStoreInfo> info = map::TiledLaneStore::ReadInfo(store);
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->name, "bloomfield");
  EXPECT_EQ(info->frame.utm_zone, 17);
  EXPECT_GT(info->tiles_total, 1);
  ASSERT_EQ(Run(absl::StrCat("info --store '", store.string(), "'")), 0) << Stderr();
  EXPECT_THAT(Stdout(), HasSubstr(info->store_version));
}

TEST_F(MapCliTest, FramePrintsARegionsEntryWithTheZoneAndCentreOfTheExtract) {
  ASSERT_EQ(Run(absl::StrCat("frame --osm '", osm_.string(), "' --name bloomfield")), 0)
      << Stderr();
  // The extract states lon -79.959 to -79.945, lat 40.459 to 40.467 (its <bounds>).
  EXPECT_THAT(Stdout(), HasSubstr("bloomfield:\n"));
  EXPECT_THAT(Stdout(),
              HasSubstr("frame: {utm_zone: 17, origin_lat: 40.463, origin_lon: -79.952}"));
  // What it prints is a regions entry the config reader takes.
  const std::string entry = Stdout().substr(Stdout().find("bloomfield:\n"));
  absl::StatusOr<ConfigNode> parsed = ConfigNode::ParseString(entry, "frame output");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_TRUE(parsed->HasMapping("bloomfield"));
}

TEST_F(MapCliTest, UsageErrorsExitTwo) {
  EXPECT_EQ(Run(""), 2);
  EXPECT_EQ(Run(absl::StrCat("build --osm '", osm_.string(), "' --out '", dir_.string(), "/x'")),
            2);
  EXPECT_EQ(Run(absl::StrCat("build --osm '", osm_.string(), "' --out '", dir_.string(),
                             "/x' --utm-zone 61 --origin-lat 40 --origin-lon -80")),
            2);
  EXPECT_EQ(Run(absl::StrCat("frame --osm '", osm_.string(), "' --name Bloomfield")), 2);
  EXPECT_THAT(Stderr(), HasSubstr("--name"));
}

TEST_F(MapCliTest, Lanelet2WritesTheConversionOfTheArchive) {
  const fs::path out = dir_ / "austin.osm";
  ASSERT_EQ(Run(absl::StrCat("lanelet2 --from-av2 '", av2_map_.string(), "' --city austin --out '",
                             out.string(), "'")),
            0)
      << Stderr();
  absl::StatusOr<map::HdMap> map = map::LoadHdMapFile(av2_map_);
  ASSERT_TRUE(map.ok()) << map.status();
  absl::StatusOr<map_tool::Lanelet2Conversion> conversion =
      map_tool::ConvertAv2ToLanelet2(*map, *geo::FindAv2CityFrame("ATX"));
  ASSERT_TRUE(conversion.ok()) << conversion.status();
  EXPECT_EQ(ReadFile(out), conversion->osm_xml);
  EXPECT_THAT(Stdout(), HasSubstr(absl::StrCat(
                            conversion->num_lanes, " lanes, ", conversion->num_nodes, " nodes, ",
                            conversion->num_ways, " ways, ", conversion->num_intersection_lanes,
                            " intersection lanes, frame ATX")));
}

TEST_F(MapCliTest, Lanelet2TakesTheCityFromASensorLogArchiveName) {
  const fs::path archive = dir_ / "log_map_archive_0a1e6f0a____ATX_city_74806.json";
  fs::copy_file(av2_map_, archive);
  ASSERT_EQ(Run(absl::StrCat("lanelet2 --from-av2 '", archive.string(), "' --out '",
                             (dir_ / "out.osm").string(), "'")),
            0)
      << Stderr();
  EXPECT_THAT(Stdout(), HasSubstr("frame ATX"));
}

TEST_F(MapCliTest, Lanelet2WithoutAKnownCityIsAUsageError) {
  const std::string out = (dir_ / "out.osm").string();
  EXPECT_EQ(Run(absl::StrCat("lanelet2 --from-av2 '", av2_map_.string(), "' --city Gotham --out '",
                             out, "'")),
            2);
  EXPECT_THAT(Stderr(), HasSubstr("Gotham"));
  EXPECT_EQ(Run(absl::StrCat("lanelet2 --from-av2 '", av2_map_.string(), "' --out '", out, "'")),
            2);
  EXPECT_THAT(Stderr(), HasSubstr("--city"));
  EXPECT_FALSE(fs::exists(out));
}

TEST_F(MapCliTest, Lanelet2FailsNamingAMissingArchive) {
  const fs::path missing = dir_ / "no_such_log_map_archive.json";
  EXPECT_EQ(Run(absl::StrCat("lanelet2 --from-av2 '", missing.string(), "' --city PIT --out '",
                             (dir_ / "out.osm").string(), "'")),
            1);
  EXPECT_THAT(Stderr(), HasSubstr(missing.string()));
}

}  // namespace
}  // namespace hivt
