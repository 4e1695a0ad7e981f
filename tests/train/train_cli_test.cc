// The hivt-train binary end to end on a bundled scene with a small model: exit codes (0 ok,
// 1 failure, 2 usage), the files it writes, --resume continuing after the last epoch, and the
// refusal of a split that puts one log in two of --train, --val and --test.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "support/binary_test.h"

namespace hivt {
namespace {

using ::testing::HasSubstr;

struct Result {
  int exit_code = -1;
  std::string out;
  std::string err;
};

class TrainCliTest : public testing::BinaryTest {
 protected:
  TrainCliTest() : BinaryTest(HIVT_TRAIN_BINARY, "hivt_train_cli") {}

  Result Run(const std::string& args) {
    const int exit_code = BinaryTest::Run(args);
    return {exit_code, Stdout(), Stderr()};
  }

  std::string SmallRun(int epochs) const {
    return absl::StrCat("--train '", scene_.string(), "' --val '", austin_.string(), "' --out '",
                        (dir_ / "run").string(),
                        "' --embed-dim 16 --num-heads 2 --temporal-layers 1 --global-layers 1"
                        " --threads 1 --batch-size 1 --epochs ",
                        epochs);
  }

  const std::filesystem::path scene_ =
      SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";
  const std::filesystem::path austin_ =
      SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151";

  // A scene directory `name` under the scratch directory: the bundled scene's scenario.csv, and
  // `meta` as its meta.json unless empty.
  std::filesystem::path SceneCopy(const std::string& name, const std::string& meta = "") const {
    const std::filesystem::path dir = dir_ / "scenes" / name;
    std::filesystem::create_directories(dir);
    std::filesystem::copy_file(scene_ / "scenario.csv", dir / "scenario.csv");
    if (!meta.empty()) std::ofstream(dir / "meta.json") << meta;
    return dir;
  }
};

TEST_F(TrainCliTest, TrainsValidatesCheckpointsAndResumes) {
  const Result first = Run(SmallRun(1));
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_THAT(first.out, HasSubstr("data: 1 training scenes, 1 validation scenes"));
  EXPECT_THAT(first.out, HasSubstr("epoch 1/1 lr"));
  for (const char* file : {"last/weights.pt", "last/optimizer.pt", "last/trainer.json",
                           "best_weights.pt", "metrics.csv", "card.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir_ / "run" / file)) << file;
  }
  const std::string card = ReadFile(dir_ / "run/card.json");
  EXPECT_THAT(card, HasSubstr("\"selected_by\": \"all minFDE6\""));
  EXPECT_THAT(card, HasSubstr("\"logs\""));
  EXPECT_THAT(card, HasSubstr("\"3bffdcff-c3a7-38b6-a0f2-64196d130958\""));  // the window's log

  const Result resumed = Run(SmallRun(2) + " --resume");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_THAT(resumed.out, HasSubstr("resumed after epoch 1"));
  EXPECT_THAT(resumed.out, HasSubstr("epoch 2/2 lr"));
  EXPECT_THAT(resumed.out, ::testing::Not(HasSubstr("epoch 1/2 lr")));
  const std::string csv = ReadFile(dir_ / "run/metrics.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 3) << csv;  // header + two epochs
}

TEST_F(TrainCliTest, OsmRunsLeaveOutScenesNoRegionCovers) {
  // Pittsburgh gets a region of one road 6 km south-west of the Pittsburgh scene; the Miami scene
  // lies in the Edgewater region.
  const std::filesystem::path far_road = dir_ / "far_road.osm";
  std::ofstream(far_road) << R"(<?xml version="1.0" encoding="UTF-8"?>
<osm version="0.6">
  <node id="1" lat="40.4100" lon="-80.0200"/>
  <node id="2" lat="40.4110" lon="-80.0190"/>
  <way id="10"><nd ref="1"/><nd ref="2"/><tag k="highway" v="residential"/></way>
</osm>
)";
  const std::filesystem::path miami =
      SourceDir() / "data/scenes/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000";
  const std::string edgewater = (SourceDir() / "data/osm/mia_edgewater.navmap.osm").string();
  const std::string small_model =
      " --embed-dim 16 --num-heads 2 --temporal-layers 1 --global-layers 1 --threads 1"
      " --batch-size 1 --epochs 1 --max-steps-per-epoch 1";
  const Result result =
      Run(absl::StrCat("--train '", scene_.string(), "' '", miami.string(), "' --out '",
                       (dir_ / "run").string(), "' --map-source osm --osm PIT='", far_road.string(),
                       "' --osm MIA='", edgewater, "'", small_model));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_THAT(result.out,
              HasSubstr("data: 1 training scenes, 0 validation scenes, map source osm"));
  EXPECT_THAT(result.out, HasSubstr("left out 1 training and 0 validation scenes"));
  EXPECT_THAT(ReadFile(dir_ / "run/card.json"), HasSubstr("\"left_out_uncovered_by_osm\""));

  const Result no_city =
      Run(absl::StrCat("--train '", scene_.string(), "' --out '", (dir_ / "run2").string(),
                       "' --map-source osm --osm MIA='", edgewater, "'", small_model));
  EXPECT_EQ(no_city.exit_code, 1);
  EXPECT_THAT(no_city.err, HasSubstr("city PIT has no --osm PIT=FILE"));
}

TEST_F(TrainCliTest, UsageAndDataErrorsHaveTheirExitCodes) {
  EXPECT_EQ(Run("--out x").exit_code, 2);  // --train missing
  EXPECT_EQ(Run("--train x --out y --map-source lidar").exit_code, 2);
  const Result missing = Run(absl::StrCat("--train '", (dir_ / "nowhere").string(), "' --out '",
                                          (dir_ / "run").string(), "'"));
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_THAT(missing.err, HasSubstr("no scene directory"));
}

TEST_F(TrainCliTest, RefusesALogInTwoSplits) {
  // Exit 2 naming the log, before any scene is read, whichever two splits share it and however
  // the scene names its log.
  const std::string out = absl::StrCat(" --out '", (dir_ / "run").string(), "'");
  const std::string log = "3bffdcff-c3a7-38b6-a0f2-64196d130958";

  // Another window of the training window's log, held out for validation.
  const std::filesystem::path window = SceneCopy(log + "_s020");
  const Result windows =
      Run(absl::StrCat("--train '", scene_.string(), "' --val '", window.string(), "'", out));
  EXPECT_EQ(windows.exit_code, 2);
  EXPECT_THAT(windows.err, HasSubstr(absl::StrCat("log ", log, ": scenes in --train")));
  EXPECT_THAT(windows.err, HasSubstr("and --val"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "run"));

  // A synthetic scene drawn on a test log's map (meta.json names the log), in training.
  const std::filesystem::path synthetic =
      SceneCopy("hd_drawn_000000", R"({"log": "0a1e6f0a-1817-4a98-b02e-db8c9327d151"})");
  const Result drawn = Run(absl::StrCat("--train '", synthetic.string(), "' --val '",
                                        scene_.string(), "' --test '", austin_.string(), "'", out));
  EXPECT_EQ(drawn.exit_code, 2);
  EXPECT_THAT(drawn.err, HasSubstr("log 0a1e6f0a-1817-4a98-b02e-db8c9327d151: scenes in --train"));
  EXPECT_THAT(drawn.err, HasSubstr("and --test"));

  // A synthetic scene without meta.json whose map archive links into a log's scene directory.
  const std::filesystem::path linked = SceneCopy("hd_linked_000000");
  const std::filesystem::path map = SourceDir() /
                                    "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151" /
                                    "log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151.json";
  std::filesystem::create_symlink(map, linked / map.filename());
  const Result link =
      Run(absl::StrCat("--train '", linked.string(), "' --val '", austin_.string(), "'", out));
  EXPECT_EQ(link.exit_code, 2);
  EXPECT_THAT(link.err, HasSubstr("log 0a1e6f0a-1817-4a98-b02e-db8c9327d151: scenes in --train"));

  // nuScenes windows name their scene in meta.json; two windows of one scene share the log.
  const std::filesystem::path w0 = SceneCopy("scene-0103_w000", R"({"scene": "scene-0103"})");
  const std::filesystem::path w1 = SceneCopy("boston_later", R"({"scene": "scene-0103"})");
  const Result scenes =
      Run(absl::StrCat("--train '", w0.string(), "' --val '", w1.string(), "'", out));
  EXPECT_EQ(scenes.exit_code, 2);
  EXPECT_THAT(scenes.err, HasSubstr("log scene-0103: scenes in --train"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "run"));
}

}  // namespace
}  // namespace hivt
