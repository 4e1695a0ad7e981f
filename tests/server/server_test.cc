#include "server/server.h"

#include <memory>

#include <absl/strings/match.h>
#include <absl/time/clock.h>
#include <gtest/gtest.h>

namespace hivt::server {
namespace {

// The constant-velocity server on loopback ports chosen by the system, without OSM regions.
ServerConfig LoopbackConfig() {
  ServerConfig config;
  config.listen_address = "127.0.0.1:0";
  config.metrics_listen_address = "127.0.0.1:0";
  config.predictor.kind = "constant_velocity";
  config.maps.osm.regions.clear();
  return config;
}

TEST(HivtServerTest, ServesThenDrainsFullyWhenNoWorkIsRunning) {
  absl::StatusOr<std::unique_ptr<HivtServer>> server = HivtServer::Create(LoopbackConfig());
  ASSERT_TRUE(server.ok()) << server.status();
  ASSERT_TRUE((*server)->Serve().ok());
  EXPECT_TRUE((*server)->Drain(absl::Now() + absl::Seconds(2)).ok());
}

TEST(HivtServerTest, CreateFailsNamingAnHdMapDirectoryThatIsMissing) {
  ServerConfig config = LoopbackConfig();
  config.maps.hd_map_dir = "/nonexistent/hd-maps";
  absl::StatusOr<std::unique_ptr<HivtServer>> server = HivtServer::Create(config);
  ASSERT_FALSE(server.ok());
  EXPECT_TRUE(absl::StrContains(server.status().message(), "/nonexistent/hd-maps"))
      << server.status();
}

}  // namespace
}  // namespace hivt::server
