#include "serving/server_config.h"

#include <gtest/gtest.h>

namespace hivt::serving {
namespace {

TEST(ServerConfigTest, DefaultsAreValid) { EXPECT_TRUE(ServerConfig().Validate().ok()); }

TEST(ServerConfigTest, ReadsEverySectionAndKeepsDefaultsForTheRest) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "server:\n  listen: 0.0.0.0:7000\n  drain_timeout_s: 2.5\n"
      "limits:\n  max_agents_per_scene: 32\nexecutor:\n  worker_threads: 3\n",
      "test.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->listen_address, "0.0.0.0:7000");
  EXPECT_EQ(config->drain_timeout, absl::Milliseconds(2500));
  EXPECT_EQ(config->limits.max_agents_per_scene, 32);
  EXPECT_EQ(config->executor.worker_threads, 3);
  EXPECT_EQ(config->limits.max_scenes_per_request,
            scene::ValidationLimits().max_scenes_per_request);
}

TEST(ServerConfigTest, RejectsAnUnknownKeyByItsPath) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("executor:\n  workers: 3\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("executor.workers: unknown key"), std::string::npos)
      << config.status();
}

TEST(ServerConfigTest, RejectsAnInvalidValueByItsPath) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("executor:\n  worker_threads: 0\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("executor.worker_threads"), std::string::npos);
}

TEST(ServerConfigTest, PrintedConfigParsesBackToTheSameValues) {
  ServerConfig original;
  original.metrics_listen_address = "127.0.0.1:9999";
  original.executor.max_queued_requests = 17;
  absl::StatusOr<ServerConfig> round_trip = ParseServerConfig(ToYaml(original), "printed");
  ASSERT_TRUE(round_trip.ok()) << round_trip.status();
  EXPECT_EQ(ToYaml(*round_trip), ToYaml(original));
}

}  // namespace
}  // namespace hivt::serving
