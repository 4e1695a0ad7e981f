// The hivt-synth-traffic binary: scene directories on an HD map (scenario.csv plus a link to the
// map archive), on an AV2 city's OSM region and on a region outside the AV2 cities in its own
// frame, each read back by the scene loaders; exit 2 on usage errors.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "inspect/scene_source.h"
#include "scene/scenario_csv.h"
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

TEST_F(SynthCliTest, WritesOsmScenesOfARegionOutsideTheAv2CitiesInItsFrame) {
  const fs::path osm = SourceDir() / "data/osm/liechtenstein-2024-03-04.osm.pbf";
  ASSERT_EQ(Run(absl::StrCat("--osm '", osm.string(),
                             "' --region liechtenstein --utm-zone 32 "
                             "--origin-lat 47.141 --origin-lon 9.521 --out '",
                             (dir_ / "out").string(), "' --scenes 2 --seed 7 --prefix vaduz")),
            0)
      << Stderr();
  absl::StatusOr<scene::ScenarioFile> scenario =
      scene::ReadScenarioCsv(dir_ / "out" / "vaduz_000000" / "scenario.csv");
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  EXPECT_FALSE(scenario->scene.city.has_value());
  EXPECT_EQ(scenario->scene.region, "liechtenstein") << "the city column names the region";
  // Positions in the region's own frame: within the country's ~25 km of the Vaduz origin.
  for (const scene::AgentInput& agent : scenario->scene.agents) {
    for (const scene::AgentState& state : agent.history) {
      if (!state.valid) continue;
      EXPECT_LT(std::hypot(state.x_m, state.y_m), 30'000.0) << agent.track_id;
    }
  }
  // The bundled Vaduz scenes are what the same command wrote (data/synthetic/.../meta.json).
  ASSERT_EQ(Run(absl::StrCat("--osm '", osm.string(),
                             "' --region liechtenstein --utm-zone 32 "
                             "--origin-lat 47.141 --origin-lon 9.521 --out '",
                             (dir_ / "all").string(), "' --scenes 43 --seed 7 --prefix vaduz")),
            0)
      << Stderr();
  std::ifstream regenerated(dir_ / "all" / "vaduz_000042" / "scenario.csv");
  std::ifstream bundled(SourceDir() / "data/synthetic/liechtenstein/vaduz_000042/scenario.csv");
  const std::string a((std::istreambuf_iterator<char>(regenerated)), {});
  const std::string b((std::istreambuf_iterator<char>(bundled)), {});
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, b) << "the bundled scene is reproducible from its seed";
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
  EXPECT_EQ(Run(absl::StrCat("--osm '", osm.string(),
                             "' --region Vaduz --origin-lat 47 "
                             "--origin-lon 9.5 --out '",
                             dir_.string(), "'")),
            2);
  EXPECT_THAT(Stderr(), HasSubstr("--region"));
  EXPECT_EQ(
      Run(absl::StrCat("--osm '", osm.string(), "' --region vaduz --out '", dir_.string(), "'")),
      2);
}

}  // namespace
}  // namespace hivt
