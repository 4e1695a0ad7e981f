// The hivt-map binary (tools/map): build writes a store that info describes and the region cache
// serves; frame prints a regions entry whose frame the server accepts; exit 2 on usage errors.
#include <filesystem>
#include <string>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/config_reader.h"
#include "common/paths.h"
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

}  // namespace
}  // namespace hivt
