// FixturePath's order (shared copy, repository copy, shared path), that every input the bundled
// fixtures name is in the repository, and the set rule of HoldsTheFixtureSet.
#include "support/fixture_paths.h"

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/paths.h"
#include "support/scoped_env.h"

namespace hivt::testing {
namespace {

namespace fs = std::filesystem;

constexpr char kCase[] = "fixtures/hivt/a_hivt64_av1_single";

// An empty shared root of the test's own, as HIVT_SHARED_DIR, with CI unset.
class FixturePathTest : public ::testing::Test {
 protected:
  FixturePathTest()
      : shared_(fs::path(::testing::TempDir()) /
                ("fixture_paths_test_" +
                 std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()))),
        shared_dir_("HIVT_SHARED_DIR", shared_.c_str()),
        ci_("CI", nullptr) {
    fs::remove_all(shared_);
    fs::create_directories(shared_);
  }
  ~FixturePathTest() override { fs::remove_all(shared_); }

  const fs::path shared_;
  const ScopedEnv shared_dir_;
  const ScopedEnv ci_;
};

TEST_F(FixturePathTest, PrefersTheSharedCopyThenTheRepositorysThenNamesTheSharedPath) {
  EXPECT_EQ(FixturePath(kCase), SourceDir() / "tests/fixtures/hivt/a_hivt64_av1_single");
  EXPECT_TRUE(IsBundledFixture(kCase));
  EXPECT_EQ(FixturePath("data/av2_sensor/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000/scenario.csv"),
            SourceDir() / "data/scenes/7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000/scenario.csv");
  EXPECT_EQ(FixturePath("data/osm/navmap/pit_bloomfield.navmap.osm"),
            SourceDir() / "data/osm/pit_bloomfield.navmap.osm");

  fs::create_directories(shared_ / kCase);
  EXPECT_EQ(FixturePath(kCase), shared_ / kCase);
  EXPECT_FALSE(IsBundledFixture(kCase));

  const std::string absent = "fixtures/hivt/c_hivt128_av2_single";
  EXPECT_EQ(FixturePath(absent), shared_ / absent);
  EXPECT_FALSE(IsBundledFixture(absent));
}

// A bundled scene whose scenario, map or OSM file the repository lacks would fail without
// ../shared instead of checking anything.
TEST_F(FixturePathTest, EveryInputABundledFixtureNamesIsInTheRepository) {
  std::vector<std::string> inputs;
  const auto read_meta = [](const fs::path& file) {
    return nlohmann::json::parse(std::ifstream(file), nullptr, /*allow_exceptions=*/false);
  };
  const std::vector<std::string> preprocess =
      FixtureDirectories("fixtures/preprocess", "meta.json");
  EXPECT_FALSE(preprocess.empty());
  for (const std::string& scene : preprocess) {
    const nlohmann::json meta =
        read_meta(FixturePath("fixtures/preprocess/" + scene + "/meta.json"));
    ASSERT_TRUE(meta.contains("source")) << scene;
    inputs.push_back(meta["source"]["scenario"].get<std::string>());
    if (meta["source"]["map"].is_string()) {
      inputs.push_back(meta["source"]["map"].get<std::string>());
    }
  }
  const std::vector<std::string> osm = FixtureDirectories("fixtures/osm", "meta.json");
  EXPECT_FALSE(osm.empty());
  for (const std::string& scene : osm) {
    const nlohmann::json meta = read_meta(FixturePath("fixtures/osm/" + scene + "/meta.json"));
    ASSERT_TRUE(meta.contains("sources")) << scene;
    inputs.push_back(meta["scenario"].get<std::string>());
    for (const auto& [name, source] : meta["sources"].items()) {
      inputs.push_back(source["osm"].get<std::string>());
      for (const auto& other : source.value("same_output_for", nlohmann::json::array())) {
        inputs.push_back(other.get<std::string>());
      }
    }
  }
  for (const std::string& input : inputs) {
    EXPECT_TRUE(IsBundledFixture(input)) << input;
    EXPECT_TRUE(fs::exists(FixturePath(input))) << input;
  }
}

TEST_F(FixturePathTest, TheBundledSubsetHoldsAPartOfTheSetAndTheSharedRootAllOfIt) {
  const std::vector<std::string> cases = {"a_hivt64_av1_single", "b_hivt64_av1_batch3"};
  EXPECT_EQ(FixtureDirectories("fixtures/hivt", "config.json"),
            std::vector<std::string>{"a_hivt64_av1_single"});
  EXPECT_TRUE(HoldsTheFixtureSet("fixtures/hivt", "config.json", cases));
  EXPECT_FALSE(HoldsTheFixtureSet("fixtures/hivt", "config.json", {"b_hivt64_av1_batch3"}));
  {
    const ScopedEnv ci("CI", "true");
    EXPECT_FALSE(HoldsTheFixtureSet("fixtures/hivt", "config.json", cases))
        << "CI runs with the shared fixtures";
  }

  for (const std::string& name : cases) {
    fs::create_directories(shared_ / "fixtures/hivt" / name);
    std::ofstream(shared_ / "fixtures/hivt" / name / "config.json") << "{}";
  }
  EXPECT_EQ(FixtureDirectories("fixtures/hivt", "config.json"), cases);
  EXPECT_TRUE(HoldsTheFixtureSet("fixtures/hivt", "config.json", cases));
  EXPECT_FALSE(HoldsTheFixtureSet("fixtures/hivt", "config.json",
                                  {"a_hivt64_av1_single", "b_hivt64_av1_batch3", "c"}));
}

}  // namespace
}  // namespace hivt::testing
