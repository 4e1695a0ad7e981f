// The hivt-train binary end to end on a bundled scene with a small model: exit codes (0 ok,
// 1 failure, 2 usage), the files it writes, and --resume continuing after the last epoch.
#include <algorithm>
#include <filesystem>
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
    return absl::StrCat("--train '", scene_.string(), "' --val '", scene_.string(), "' --out '",
                        (dir_ / "run").string(),
                        "' --embed-dim 16 --num-heads 2 --temporal-layers 1 --global-layers 1"
                        " --threads 1 --batch-size 1 --epochs ",
                        epochs);
  }

  const std::filesystem::path scene_ =
      SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";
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
  EXPECT_THAT(ReadFile(dir_ / "run/card.json"), HasSubstr("\"selected_by\": \"all minFDE6\""));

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
  const Result result = Run(
      absl::StrCat("--train '", scene_.string(), "' '", miami.string(), "' --val '", miami.string(),
                   "' --out '", (dir_ / "run").string(), "' --map-source osm --osm PIT='",
                   far_road.string(), "' --osm MIA='", edgewater, "'", small_model));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_THAT(result.out,
              HasSubstr("data: 1 training scenes, 1 validation scenes, map source osm"));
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

}  // namespace
}  // namespace hivt
