// HivtOptions validation and reading the fixtures' config.json.
#include "model/hivt_options.h"

#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "model/fixture_cases.h"
#include "model/parity.h"

namespace hivt::model {
namespace {

using ::testing::HasSubstr;

TEST(HivtOptionsTest, DefaultsAreValid) { EXPECT_TRUE(HivtOptions().Validate().ok()); }

TEST(HivtOptionsTest, RejectsHeadsThatDoNotDivideTheEmbedding) {
  HivtOptions options;
  options.num_heads = 7;
  EXPECT_THAT(options.Validate().message(), HasSubstr("model.num_heads"));
}

TEST(HivtOptionsTest, RejectsUnknownDevicesAndNonPositiveRadii) {
  HivtOptions options;
  options.device = "tpu";
  EXPECT_THAT(options.Validate().message(), HasSubstr("model.device"));
  options.device = "cuda:1";
  EXPECT_TRUE(options.Validate().ok());
  options.map_radius = 0;
  EXPECT_THAT(options.Validate().message(), HasSubstr("model.map_radius"));
}

TEST(HivtOptionsTest, RejectsADropoutOutsideZeroToOne) {
  HivtOptions options;
  options.dropout = 1.0;
  EXPECT_THAT(options.Validate().message(), HasSubstr("model.dropout"));
  options.dropout = -0.1;
  EXPECT_THAT(options.Validate().message(), HasSubstr("model.dropout"));
  options.dropout = 0.0;
  EXPECT_TRUE(options.Validate().ok());
}

TEST(HivtOptionsTest, RejectsEmptyPassBudgets) {
  HivtOptions options;
  options.max_edges_per_pass = 0;
  EXPECT_THAT(options.Validate().message(), HasSubstr("model.max_edges_per_pass"));
  options.max_edges_per_pass = 1;
  options.max_local_rows_per_pass = 0;
  EXPECT_THAT(options.Validate().message(), HasSubstr("model.max_local_rows_per_pass"));
}

TEST(HivtOptionsTest, ReadsFixtureConfigWithMapRadiusDefaultingToLocalRadius) {
  const std::filesystem::path config = testing::FixtureCase("c_hivt128_av2_single") / "config.json";
  if (!std::filesystem::exists(config)) GTEST_SKIP() << "missing " << config;
  absl::StatusOr<HivtOptions> options = OptionsFromFixtureConfig(config);
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->embed_dim, 128);
  EXPECT_EQ(options->historical_steps, 50);
  EXPECT_EQ(options->future_steps, 60);
  EXPECT_TRUE(options->parallel);
  EXPECT_FALSE(options->class_input);
  EXPECT_EQ(options->map_radius, 50.0);
}

TEST(HivtOptionsTest, ConfigWithUnknownOrMistypedKeysNamesTheKey) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / "hivt_options_test_config.json";
  {
    std::ofstream out(path);
    out << R"({"model": {"embed_dim": 64, "class_input": true, "map_radius": 100, "radius": 3}})";
  }
  EXPECT_THAT(OptionsFromFixtureConfig(path).status().message(),
              HasSubstr("model.radius: unknown key"));
  {
    std::ofstream out(path);
    out << R"({"model": {"embed_dim": "64"}})";
  }
  EXPECT_THAT(OptionsFromFixtureConfig(path).status().message(), HasSubstr("model.embed_dim"));
  {
    std::ofstream out(path);
    out << R"({"model": {"embed_dim": 64, "class_input": true, "map_radius": 100}})";
  }
  absl::StatusOr<HivtOptions> options = OptionsFromFixtureConfig(path);
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_TRUE(options->class_input);
  EXPECT_EQ(options->map_radius, 100.0);
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace hivt::model
