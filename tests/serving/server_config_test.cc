#include "serving/server_config.h"

#include <filesystem>
#include <set>
#include <string>
#include <utility>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>

#include "common/paths.h"

namespace hivt::serving {
namespace {

TEST(ServerConfigTest, DefaultsAreValid) { EXPECT_TRUE(ServerConfig().Validate().ok()); }

TEST(ServerConfigTest, ReadsEverySectionAndKeepsDefaultsForTheRest) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "server:\n  listen: 0.0.0.0:7000\n  drain_timeout_s: 2.5\n  tls:\n    mode: plaintext\n"
      "limits:\n  max_agents_per_scene: 32\n"
      "batching:\n  workers: 3\n  max_batch_delay_ms: 1.5\n  max_batch_scenes: 8\n",
      "test.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->listen_address, "0.0.0.0:7000");
  EXPECT_EQ(config->tls.mode, TransportSecurity::kPlaintext);
  EXPECT_EQ(config->drain_timeout, absl::Milliseconds(2500));
  EXPECT_EQ(config->limits.max_agents_per_scene, 32);
  EXPECT_EQ(config->batching.workers, 3);
  EXPECT_EQ(config->batching.max_batch_delay, absl::Microseconds(1500));
  EXPECT_EQ(config->batching.max_batch_scenes, 8);
  EXPECT_EQ(config->batching.max_queued_scenes, BatcherOptions().max_queued_scenes);
  EXPECT_EQ(config->limits.max_scenes_per_request,
            scene::ValidationLimits().max_scenes_per_request);
}

TEST(ServerConfigTest, RejectsAnUnknownKeyByItsPath) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("batching:\n  worker_threads: 3\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("batching.worker_threads: unknown key"),
            std::string::npos)
      << config.status();
}

TEST(ServerConfigTest, RejectsAnInvalidValueByItsPath) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("batching:\n  workers: 0\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("batching.workers"), std::string::npos);
}

TEST(ServerConfigTest, PrintedConfigParsesBackToTheSameValues) {
  ServerConfig original;
  original.metrics_listen_address = "127.0.0.1:9999";
  original.batching.max_queued_scenes = 170;
  original.batching.max_batch_delay = absl::Microseconds(2500);
  original.batching.fairness_window = absl::Milliseconds(750);
  original.batching.max_queued_bytes = int64_t{300} << 20;
  original.maps.osm.max_waiters = 3;
  absl::StatusOr<ServerConfig> round_trip = ParseServerConfig(ToYaml(original), "printed");
  ASSERT_TRUE(round_trip.ok()) << round_trip.status();
  EXPECT_EQ(ToYaml(*round_trip), ToYaml(original));
}

TEST(ServerConfigTest, ServesPlaintextBeyondLoopbackOnlyWhenToldTo) {
  for (const char* address : {"0.0.0.0:50051", "[::]:50051", "10.1.2.3:50051"}) {
    absl::StatusOr<ServerConfig> config =
        ParseServerConfig(absl::StrCat("server:\n  listen: \"", address, "\"\n"), "t.yaml");
    ASSERT_FALSE(config.ok()) << address;
    EXPECT_NE(config.status().message().find("server.tls.mode: not set"), std::string::npos)
        << config.status();
  }
  for (const char* address : {"127.0.0.1:0", "localhost:50051", "[::1]:50051"}) {
    EXPECT_TRUE(
        ParseServerConfig(absl::StrCat("server:\n  listen: \"", address, "\"\n"), "t.yaml").ok())
        << address;
  }
}

TEST(ServerConfigTest, ReadsTlsFilesAndChecksWhatEachModeNeeds) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "server:\n  listen: 0.0.0.0:443\n  tls:\n    mode: mtls\n    cert_file: /etc/tls/s.pem\n"
      "    key_file: /etc/tls/s.key\n    client_ca_file: /etc/tls/ca.pem\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->tls.mode, TransportSecurity::kMutualTls);
  EXPECT_EQ(config->tls.cert_file, "/etc/tls/s.pem");
  EXPECT_EQ(config->tls.client_ca_file, "/etc/tls/ca.pem");
  absl::StatusOr<ServerConfig> round_trip = ParseServerConfig(ToYaml(*config), "printed");
  ASSERT_TRUE(round_trip.ok()) << round_trip.status();
  EXPECT_EQ(ToYaml(*round_trip), ToYaml(*config));

  const std::pair<const char*, const char*> broken[] = {
      {"server:\n  tls:\n    mode: tls\n    key_file: k\n", "server.tls.cert_file: required"},
      {"server:\n  tls:\n    mode: tls\n    cert_file: c\n", "server.tls.key_file: required"},
      {"server:\n  tls:\n    mode: mtls\n    cert_file: c\n    key_file: k\n",
       "server.tls.client_ca_file: required"},
      {"server:\n  tls:\n    mode: tls\n    cert_file: c\n    key_file: k\n"
       "    client_ca_file: a\n",
       "server.tls.client_ca_file: only used with mode mtls"},
      {"server:\n  tls:\n    mode: plaintext\n    cert_file: c\n", "mode is not tls or mtls"},
      {"server:\n  tls:\n    mode: ssl\n", "server.tls.mode: expected plaintext, tls or mtls"},
      {"server:\n  max_concurrent_streams: 0\n", "server.max_concurrent_streams"},
  };
  for (const auto& [yaml, message] : broken) {
    absl::StatusOr<ServerConfig> bad = ParseServerConfig(yaml, "t.yaml");
    ASSERT_FALSE(bad.ok()) << yaml;
    EXPECT_NE(bad.status().message().find(message), std::string::npos) << bad.status();
  }
}

TEST(ServerConfigTest, RejectsAQueueTooSmallForTheLargestRequest) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "limits:\n  max_scenes_per_request: 64\nbatching:\n  max_queued_scenes: 32\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("batching.max_queued_scenes"), std::string::npos)
      << config.status();
}

TEST(ServerConfigTest, RejectsAnAgentBoundThatTheLargestRequestCannotFit) {
  // 4 scenes of 256 agents are a valid request; a queue of 1000 agents could never admit it.
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "limits:\n  max_scenes_per_request: 4\n  max_agents_per_scene: 256\n"
      "batching:\n  max_queued_agents: 1000\n",
      "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("batching.max_queued_agents"), std::string::npos)
      << config.status();
  EXPECT_NE(config.status().message().find("1024"), std::string::npos) << config.status();
}

TEST(ServerConfigTest, RejectsAByteBoundBelowFourLargestMessages) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "server:\n  max_message_bytes: 16777216\nbatching:\n  max_queued_mb: 32\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_NE(config.status().message().find("batching.max_queued_mb"), std::string::npos)
      << config.status();
}

TEST(ServerConfigTest, IntraOpThreadsDefaultToCoresPerWorker) {
  BatcherOptions options;
  options.workers = 2;
  EXPECT_EQ(options.IntraOpThreads(/*cores=*/8), 4);
  EXPECT_EQ(options.IntraOpThreads(/*cores=*/1), 1) << "never below one thread";
  options.intra_op_threads = 3;
  EXPECT_EQ(options.IntraOpThreads(/*cores=*/8), 3) << "an explicit value wins";
}

TEST(ServerConfigTest, ReadsAHivtPredictorAndResolvesTheWeightsPath) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "predictor:\n  kind: hivt\n  name: h\n  weights: /models/w.pt\n  map_radius_m: 125\n"
      "  on_missing_map: fail\n  model:\n    embed_dim: 64\n    class_input: true\n"
      "maps:\n  hd_map_dir: /maps\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->predictor.kind, "hivt");
  EXPECT_EQ(config->predictor.hivt.weights_path, "/models/w.pt");
  EXPECT_EQ(config->predictor.hivt.model.embed_dim, 64);
  EXPECT_TRUE(config->predictor.hivt.model.class_input);
  EXPECT_EQ(config->predictor.hivt.model.map_radius, 125.0) << "one radius for lanes and pairs";
  EXPECT_EQ(config->predictor.hivt.on_missing_map, MissingMapPolicy::kFailedPrecondition);
  EXPECT_EQ(config->maps.hd_map_dir, "/maps");
  absl::StatusOr<ServerConfig> round_trip = ParseServerConfig(ToYaml(*config), "printed");
  ASSERT_TRUE(round_trip.ok()) << round_trip.status();
  EXPECT_EQ(ToYaml(*round_trip), ToYaml(*config));
}

TEST(ServerConfigTest, DefaultsServeTheBundledTrainedWeightsForEveryMapSource) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("", "empty.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const HivtPredictorOptions& hivt = config->predictor.hivt;
  EXPECT_EQ(config->predictor.kind, "hivt");
  EXPECT_TRUE(hivt.trained);
  EXPECT_EQ(hivt.model.embed_dim, 64);
  EXPECT_TRUE(hivt.model.class_input);
  EXPECT_EQ(hivt.OsmMapRadius(), 125.0);
  std::set<std::string> distinct;
  for (const std::string& path :
       {hivt.weights_path, hivt.osm_weights_path, hivt.no_map_weights_path}) {
    EXPECT_TRUE(std::filesystem::exists(path)) << path;
    distinct.insert(path);
  }
  EXPECT_EQ(distinct.size(), 3u) << "one set of weights per map source";
  EXPECT_EQ(config->maps.osm.regions.size(), 3u);
  for (const map::RegionConfig& region : config->maps.osm.regions) {
    EXPECT_TRUE(std::filesystem::exists(region.osm_path)) << region.osm_path;
  }
}

TEST(ServerConfigTest, TheDocumentedConfigStatesTheDefaults) {
  absl::StatusOr<ServerConfig> documented = LoadServerConfig(SourceDir() / "deploy/server.yaml");
  ASSERT_TRUE(documented.ok()) << documented.status();
  EXPECT_EQ(ToYaml(*documented), ToYaml(ServerConfig()));
}

TEST(ServerConfigTest, AHivtPredictorWithoutWeightsKeepsTheBundledModel) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("predictor:\n  kind: hivt\n  weights: \"\"\n  device: cpu\n", "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(ToYaml(*config), ToYaml(ServerConfig()));
}

TEST(ServerConfigTest, OwnWeightsForgetTheBundledModelsDescription) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("predictor:\n  weights: /models/w.pt\n", "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const HivtPredictorOptions& hivt = config->predictor.hivt;
  const HivtPredictorOptions plain;
  EXPECT_EQ(hivt.weights_path, "/models/w.pt");
  EXPECT_EQ(hivt.osm_weights_path, "") << "not the bundled OSM weights beside foreign HD ones";
  EXPECT_EQ(hivt.no_map_weights_path, "");
  EXPECT_FALSE(hivt.trained) << "trained only when the config says so";
  EXPECT_EQ(hivt.name, plain.name);
  EXPECT_EQ(hivt.model.embed_dim, plain.model.embed_dim);
  EXPECT_EQ(hivt.OsmMapRadius(), plain.map_radius_m);
}

TEST(ServerConfigTest, ListedOsmRegionsReplaceTheBundledOnes) {
  absl::StatusOr<ServerConfig> listed =
      ParseServerConfig("maps:\n  osm:\n    regions:\n      PIT: /osm/pit.osm\n", "t.yaml");
  ASSERT_TRUE(listed.ok()) << listed.status();
  ASSERT_EQ(listed->maps.osm.regions.size(), 1u);
  EXPECT_EQ(listed->maps.osm.regions[0].osm_path, "/osm/pit.osm");
  absl::StatusOr<ServerConfig> none =
      ParseServerConfig("maps:\n  osm:\n    regions: {}\n", "t.yaml");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->maps.osm.regions.empty());
}

TEST(ServerConfigTest, RejectsAnUnknownMissingMapPolicy) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("predictor:\n  on_missing_map: maybe\n", "t.yaml");
  EXPECT_NE(config.status().message().find("predictor.on_missing_map"), std::string::npos)
      << config.status();
}

TEST(ServerConfigTest, ReadsOsmRegionsByCityWithPathsRelativeToTheFile) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "maps:\n  osm:\n    regions:\n      PIT: /osm/pit.osm.pbf\n      MIA: /osm/mia.osm\n"
      "    memory_budget_mb: 64\n    preload: true\n    while_loading: fallback\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const map::RegionCacheOptions& osm = config->maps.osm;
  ASSERT_EQ(osm.regions.size(), 2u);
  EXPECT_EQ(osm.regions[0].city_code, "PIT");
  EXPECT_EQ(osm.regions[0].osm_path, "/osm/pit.osm.pbf");
  EXPECT_EQ(osm.regions[1].city_code, "MIA");
  EXPECT_EQ(osm.memory_budget_bytes, int64_t{64} << 20);
  EXPECT_TRUE(osm.preload);
  EXPECT_EQ(config->predictor.hivt.while_osm_loading, WhileOsmLoading::kFallback);
  absl::StatusOr<ServerConfig> round_trip = ParseServerConfig(ToYaml(*config), "printed");
  ASSERT_TRUE(round_trip.ok()) << round_trip.status();
  EXPECT_EQ(ToYaml(*round_trip), ToYaml(*config));
}

TEST(ServerConfigTest, RejectsAnUnknownWhileLoadingPolicyByItsPath) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("maps:\n  osm:\n    while_loading: later\n", "t.yaml");
  EXPECT_NE(config.status().message().find("maps.osm.while_loading"), std::string::npos)
      << config.status();
}

}  // namespace
}  // namespace hivt::serving
