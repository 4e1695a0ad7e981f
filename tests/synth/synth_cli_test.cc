// The hivt-synth-traffic binary: scene directories on an HD map (scenario.csv plus a link to the
// map archive) and on an OSM region, each read back by the scene loader hivt-train uses; exit 2
// on usage errors.
#include <filesystem>
#include <string>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "inspect/scene_source.h"
#include "scene/scene_dir.h"
#include "support/binary_test.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class SynthCliTest : public testing::BinaryTest {
 protected:
  SynthCliTest() : BinaryTest(HIVT_SYNTH_BINARY, "hivt_synth_cli") {}

  const fs::path scene_ = SourceDir() / "data/scenes/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000";
};

TEST_F(SynthCliTest, WritesHdScenesThatLoadWithTheirMap) {
  const fs::path map = scene::FindHdMapFile(scene_).value();
  ASSERT_EQ(Run(absl::StrCat("--hd-map '", map.string(), "' --out '", (dir_ / "out").string(),
                             "' --prefix mia --scenes 3 --seed 5")),
            0)
      << Stderr();
  for (const char* name : {"mia_000000", "mia_000001", "mia_000002"}) {
    const fs::path scene_dir = dir_ / "out" / name;
    ASSERT_TRUE(fs::exists(scene_dir / "scenario.csv")) << scene_dir;
    EXPECT_TRUE(fs::is_symlink(scene_dir / map.filename()));
    inspect::SceneSourceOptions options;
    options.scene_dir = scene_dir;
    absl::StatusOr<std::unique_ptr<inspect::LoadedScene>> loaded = inspect::LoadScene(options);
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    EXPECT_EQ((*loaded)->scenario.scene.city, scene::City::kMiami);  // from the map's file name
    EXPECT_EQ((*loaded)->scenario.scenario_id, name);
  }
}

TEST_F(SynthCliTest, WritesOsmScenesInTheCitysFrame) {
  const fs::path osm = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";
  ASSERT_EQ(Run(absl::StrCat("--osm '", osm.string(), "' --city PIT --out '",
                             (dir_ / "out").string(), "' --scenes 2")),
            0)
      << Stderr();
  inspect::SceneSourceOptions options;
  options.scene_dir = dir_ / "out" / "synthetic_000001";
  options.map_source = scene::MapSource::kOsm;
  options.osm_file = osm;
  absl::StatusOr<std::unique_ptr<inspect::LoadedScene>> loaded = inspect::LoadScene(options);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_GT((*loaded)->encoded.lane_segments.size(), 100u);  // the agents are on the region's roads
}

TEST_F(SynthCliTest, UsageErrorsExitTwo) {
  EXPECT_EQ(Run(absl::StrCat("--out '", dir_.string(), "'")), 2);
  EXPECT_THAT(Stderr(), HasSubstr("one of --hd-map and --osm"));
  const fs::path osm = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";
  EXPECT_EQ(Run(absl::StrCat("--osm '", osm.string(), "' --out '", dir_.string(), "'")), 2);
  EXPECT_THAT(Stderr(), HasSubstr("--city"));
  EXPECT_EQ(Run(absl::StrCat("--osm '", osm.string(), "' --city PIT --signal-share 2 --out '",
                             dir_.string(), "'")),
            2);
}

}  // namespace
}  // namespace hivt
