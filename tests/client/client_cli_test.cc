// The hivt-client binary: its usage checks, which run before it connects to anything, and predict
// with a Lanelet2 map against the real hivt-server.
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/paths.h"
#include "support/binary_test.h"
#include "support/server_process.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr char kPitScene[] = "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";

// hivt-client against a port nothing listens on: every case fails before it connects.
class ClientCliTest : public testing::BinaryTest {
 protected:
  ClientCliTest() : BinaryTest(HIVT_CLIENT_BINARY, "hivt_client_cli") {}

  static fs::path PitSceneCsv() { return SourceDir() / kPitScene / "scenario.csv"; }
};

TEST_F(ClientCliTest, AnEvalLabelThatWouldBreakTheCsvIsAUsageError) {
  for (const char* label : {"HiVT, HD", "say \\\"hd\\\""}) {
    EXPECT_EQ(Run(absl::StrCat("eval --target 127.0.0.1:1 --scenes '",
                               (SourceDir() / "data/scenes").string(), "' --csv '",
                               (dir_ / "eval.csv").string(), "' --label \"", label, "\"")),
              2)
        << label;
    EXPECT_THAT(Stderr(), HasSubstr("a label may not contain commas, quotes or line breaks"));
    EXPECT_FALSE(fs::exists(dir_ / "eval.csv"));
  }
}

TEST_F(ClientCliTest, ALanelet2FileAndALanelet2NameTogetherAreAUsageError) {
  const fs::path osm = SourceDir() / "data/lanelet2/karlsruhe_mapping_example.osm";
  EXPECT_EQ(Run(absl::StrCat("predict --target 127.0.0.1:1 --scene '", PitSceneCsv().string(),
                             "' --map-source lanelet2 --lanelet2-map '", osm.string(),
                             "' --lanelet2-name karlsruhe")),
            2);
  EXPECT_THAT(Stderr(), HasSubstr("excludes"));
}

// The real hivt-server with the bundled deploy/server.yaml (HiVT; the constant-velocity baseline
// uses no map, so only a model says which map the server built: map_source_used and map_version).
class ClientAgainstServerTest : public ClientCliTest {
 protected:
  void SetUp() override {
    ClientCliTest::SetUp();
    absl::StatusOr<std::unique_ptr<testing::ServerProcess>> server =
        testing::ServerProcess::Start({"--config", (SourceDir() / "deploy/server.yaml").string()});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
  }

  // The bundled PIT scene's AV2 map converted by hivt-map into `out`.
  static int ConvertPitMapToLanelet2(const fs::path& out) {
    fs::path archive;
    for (const fs::directory_entry& entry : fs::directory_iterator(SourceDir() / kPitScene)) {
      if (absl::StartsWith(entry.path().filename().string(), "log_map_archive_")) {
        archive = entry.path();
      }
    }
    const std::string command =
        absl::StrCat("'", HIVT_MAP_BINARY, "' lanelet2 --from-av2 '", archive.string(),
                     "' --city PIT --out '", out.string(), "'");
    return std::system(command.c_str());
  }

  std::unique_ptr<testing::ServerProcess> server_;
};

TEST_F(ClientAgainstServerTest, PredictWithAnInlineLanelet2MapIsForecastOnThatMap) {
  const fs::path osm = dir_ / "pit.osm";
  ASSERT_EQ(ConvertPitMapToLanelet2(osm), 0);
  ASSERT_EQ(Run(absl::StrCat("predict --json --target ", server_->grpc_address(), " --scene '",
                             PitSceneCsv().string(), "' --map-source lanelet2 --lanelet2-map '",
                             osm.string(), "'")),
            0)
      << Stderr();
  const nlohmann::json response = nlohmann::json::parse(Stdout(), nullptr, false);
  ASSERT_TRUE(response.is_object()) << Stdout();
  const nlohmann::json& scene = response["scenes"][0];
  EXPECT_EQ(scene["map_source_used"], "MAP_SOURCE_LANELET2");
  EXPECT_THAT(scene.value("map_version", ""), StartsWith("lanelet2:sha256:"));
  EXPECT_FALSE(scene.value("fallback", false)) << scene.value("fallback_reason", "");
}

}  // namespace
}  // namespace hivt
