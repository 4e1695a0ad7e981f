#include "server/server_config.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <absl/strings/str_split.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "model/model_card.h"

namespace hivt::server {
namespace {

using service::TransportSecurity;
using serving::HivtPredictorOptions;
using serving::MissingMapPolicy;
using serving::ModelSource;
using serving::OnModelFailure;
using serving::WhileOsmLoading;

std::string ReadText(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Fails the test unless `config` prints as YAML that reads back to the same configuration.
void ExpectRoundTrip(const ServerConfig& config) {
  absl::StatusOr<ServerConfig> round_trip = ParseServerConfig(ToYaml(config), "printed");
  ASSERT_TRUE(round_trip.ok()) << round_trip.status() << "\n" << ToYaml(config);
  EXPECT_EQ(ToYaml(*round_trip), ToYaml(config));
}

TEST(ServerConfigTest, DefaultsAreValid) { EXPECT_TRUE(ServerConfig().Validate().ok()); }

TEST(ServerConfigTest, ReadsEverySectionAndKeepsDefaultsForTheRest) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "server:\n  listen: 0.0.0.0:7000\n  drain_timeout_s: 2.5\n  tls:\n    mode: plaintext\n"
      "limits:\n  max_agents_per_scene: 32\n"
      "batching:\n  workers: 3\n  max_batch_delay_ms: 1.5\n  max_batch_scenes: 8\n"
      "  prepare_threads: 5\n  intra_op_threads: 2\n",
      "test.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->listen_address, "0.0.0.0:7000");
  EXPECT_EQ(config->tls.mode, TransportSecurity::kPlaintext);
  EXPECT_EQ(config->drain_timeout, absl::Milliseconds(2500));
  EXPECT_EQ(config->limits.max_agents_per_scene, 32);
  EXPECT_EQ(config->batching.workers, 3);
  EXPECT_EQ(config->batching.max_batch_delay, absl::Microseconds(1500));
  EXPECT_EQ(config->batching.max_batch_scenes, 8);
  EXPECT_EQ(config->runtime.prepare_threads, 5);
  EXPECT_EQ(config->runtime.intra_op_threads, 2);
  EXPECT_EQ(config->batching.max_queued_scenes, serving::BatcherOptions().max_queued_scenes);
  EXPECT_EQ(config->limits.max_scenes_per_request,
            scene::ValidationLimits().max_scenes_per_request);
  EXPECT_TRUE(config->deprecations.empty());
}

TEST(ServerConfigTest, RejectsAnUnknownKeyByItsPath) {
  for (const auto& [yaml, path] :
       {std::pair{"batching:\n  worker_threads: 3\n", "batching"},
        {"maps:\n  osm:\n    budget: 3\n", "maps.osm.budget"},
        {"predictor:\n  models:\n    lidar: x\n", "predictor.models.lidar"},
        {"tracing: {}\n", "tracing"}}) {
    absl::StatusOr<ServerConfig> config = ParseServerConfig(yaml, "t.yaml");
    ASSERT_FALSE(config.ok()) << yaml;
    EXPECT_TRUE(absl::StrContains(config.status().message(), path)) << config.status();
    EXPECT_TRUE(absl::StrContains(config.status().message(), "unknown key")) << config.status();
  }
}

TEST(ServerConfigTest, RejectsAnInvalidValueByItsPath) {
  const std::pair<const char*, const char*> broken[] = {
      {"batching:\n  workers: 0\n", "batching.workers"},
      {"batching:\n  prepare_threads: 0\n", "batching.prepare_threads: must be at least 1"},
      {"batching:\n  intra_op_threads: -1\n", "batching.intra_op_threads: must not be negative"},
      {"batching:\n  max_batch_delay_ms: soon\n", "batching.max_batch_delay_ms: expected a number"},
      {"server:\n  listen: \"\"\n", "server.listen: empty"},
      {"server:\n  drain_timeout_s: -1\n", "server.drain_timeout_s: must not be negative"},
      {"server:\n  max_message_bytes: 100\n", "server.max_message_bytes: must be at least 1024"},
      {"maps:\n  hd_memory_budget_mb: 0\n", "maps.hd_memory_budget_mb: must be at least 1"},
      {"maps:\n  osm:\n    memory_budget_mb: 0\n", "maps.osm.memory_budget_mb: must be at least 1"},
      {"maps:\n  osm:\n    max_waiters: -1\n", "maps.osm.max_waiters: must not be negative"},
      {"predictor:\n  kind: lstm\n", "predictor.kind: unknown kind 'lstm'"},
  };
  for (const auto& [yaml, message] : broken) {
    absl::StatusOr<ServerConfig> config = ParseServerConfig(yaml, "t.yaml");
    ASSERT_FALSE(config.ok()) << yaml;
    EXPECT_TRUE(absl::StrContains(config.status().message(), message)) << config.status();
  }
}

TEST(ServerConfigTest, PrintedConfigParsesBackToTheSameValues) {
  ServerConfig original;
  original.metrics_listen_address = "127.0.0.1:9999";
  original.batching.max_queued_scenes = 170;
  original.batching.max_batch_delay = absl::Microseconds(2500);
  original.batching.fairness_window = absl::Milliseconds(750);
  original.batching.max_queued_bytes = int64_t{300} << 20;
  original.runtime.intra_op_threads = 3;
  original.maps.osm.max_waiters = 3;
  original.predictor.hivt.none.reset();
  original.predictor.hivt.on_model_failure = OnModelFailure::kFail;
  ExpectRoundTrip(original);
}

TEST(ServerConfigTest, PrintedConfigCommentsEachKeyWithItsMeaning) {
  const std::string printed = ToYaml(ServerConfig());
  for (const char* line : {"  listen: \"127.0.0.1:50051\"          # gRPC HOST:PORT",
                           "  workers: 1                         # batches running at once",
                           "    while_loading: wait              # wait (until the request's"}) {
    EXPECT_TRUE(absl::StrContains(printed, line)) << line << "\n" << printed;
  }
  for (absl::string_view line : absl::StrSplit(printed, '\n')) {
    EXPECT_LE(line.size(), 100u) << line;
  }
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
  ExpectRoundTrip(*config);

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
  RuntimeOptions runtime;
  EXPECT_EQ(runtime.IntraOpThreads(/*cores=*/8, /*workers=*/2), 4);
  EXPECT_EQ(runtime.IntraOpThreads(/*cores=*/1, /*workers=*/2), 1) << "never below one thread";
  runtime.intra_op_threads = 3;
  EXPECT_EQ(runtime.IntraOpThreads(/*cores=*/8, /*workers=*/2), 3) << "an explicit value wins";
}

TEST(ServerConfigTest, DefaultsServeTheBundledModelDirectoryOfEveryMapSource) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig("", "empty.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const HivtPredictorOptions& hivt = config->predictor.hivt;
  EXPECT_EQ(config->predictor.kind, "hivt");
  ASSERT_TRUE(hivt.osm.has_value());
  ASSERT_TRUE(hivt.none.has_value());
  std::set<std::filesystem::path> distinct;
  for (const ModelSource* source : {&hivt.hd, &*hivt.osm, &*hivt.none}) {
    EXPECT_FALSE(source->stated_card.has_value());
    EXPECT_TRUE(std::filesystem::exists(source->dir / model::kModelCardFile)) << source->dir;
    EXPECT_TRUE(std::filesystem::exists(source->dir / model::kModelWeightsFile)) << source->dir;
    distinct.insert(source->dir);
  }
  EXPECT_EQ(distinct.size(), 3u) << "one model per map source";
  // The three AV2 cities' extracts and the whole of Liechtenstein in its pinned frame.
  ASSERT_EQ(config->maps.osm.regions.size(), 4u);
  for (const map::RegionConfig& region : config->maps.osm.regions) {
    EXPECT_TRUE(std::filesystem::exists(region.osm_path)) << region.osm_path;
  }
  const map::RegionConfig& liechtenstein = config->maps.osm.regions.back();
  EXPECT_EQ(liechtenstein.name, "liechtenstein");
  ASSERT_TRUE(liechtenstein.frame.has_value());
  EXPECT_EQ(liechtenstein.frame->utm_zone, 32);
  EXPECT_EQ(liechtenstein.frame->origin_lat_deg, 47.141);
  EXPECT_EQ(liechtenstein.frame->origin_lon_deg, 9.521);
}

TEST(ServerConfigTest, ReadsModelDirectoriesPerMapSourceRelativeToTheFile) {
  const std::filesystem::path dir =
      std::filesystem::path(::testing::TempDir()) / "server_config_models";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "server.yaml")
      << "predictor:\n  kind: hivt\n  models: {hd: models/a-hd, osm: /srv/models/a-osm}\n"
         "  device: cuda:1\n  on_missing_map: fail\n  on_model_failure: constant_velocity\n"
         "maps:\n  osm:\n    while_loading: unavailable\n";
  absl::StatusOr<ServerConfig> config = LoadServerConfig(dir / "server.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const HivtPredictorOptions& hivt = config->predictor.hivt;
  EXPECT_EQ(hivt.hd.dir, dir / "models/a-hd");
  ASSERT_TRUE(hivt.osm.has_value());
  EXPECT_EQ(hivt.osm->dir, "/srv/models/a-osm");
  EXPECT_FALSE(hivt.none.has_value()) << "left out: the hd model serves scenes without a map";
  EXPECT_EQ(hivt.device, "cuda:1");
  EXPECT_EQ(hivt.on_model_failure, OnModelFailure::kConstantVelocity);
  EXPECT_EQ(config->predictor.map_policy.on_missing_map, MissingMapPolicy::kFailedPrecondition);
  EXPECT_EQ(config->predictor.map_policy.while_osm_loading, WhileOsmLoading::kUnavailable);
  EXPECT_TRUE(config->deprecations.empty());
  ExpectRoundTrip(*config);
}

TEST(ServerConfigTest, AHivtPredictorNeedsAnHdModel) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("predictor:\n  models:\n    osm: /m/osm\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_TRUE(absl::StrContains(config.status().message(), "predictor.models.hd: required"))
      << config.status();
  EXPECT_TRUE(
      ParseServerConfig("predictor:\n  kind: constant_velocity\n  models: {}\n", "t.yaml").ok())
      << "constant velocity needs no model";
}

TEST(ServerConfigTest, TheDocumentedConfigIsThePrintedDefaults) {
  const std::filesystem::path documented = SourceDir() / "deploy/server.yaml";
  const std::string text = ReadText(documented);
  // deploy/server.yaml: its opening comment, then what --print-config prints for the defaults,
  // with the bundled assets named relative to deploy/.
  size_t body = 0;
  while (absl::StartsWith(absl::string_view(text).substr(body), "#")) {
    body = text.find('\n', body) + 1;
  }
  const std::string expected = ToYaml(ServerConfig(), documented.parent_path());
  if (text.substr(body) != expected) {
    const std::filesystem::path fresh = std::filesystem::path(::testing::TempDir()) / "server.yaml";
    std::ofstream(fresh) << text.substr(0, body) << expected;
    ADD_FAILURE() << documented << " is not the printed defaults; the current text is " << fresh
                  << " (cp it over deploy/server.yaml):\n"
                  << expected;
  }
  absl::StatusOr<ServerConfig> loaded = LoadServerConfig(documented);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(ToYaml(*loaded), ToYaml(ServerConfig()));
  EXPECT_TRUE(loaded->deprecations.empty());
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
  ExpectRoundTrip(*none);
}

TEST(ServerConfigTest, RejectsAnUnknownPolicyByItsPath) {
  for (const auto& [yaml, message] :
       {std::pair{"predictor:\n  on_missing_map: maybe\n",
                  "predictor.on_missing_map: expected fallback or fail, got 'maybe'"},
        {"predictor:\n  on_model_failure: retry\n",
         "predictor.on_model_failure: expected constant_velocity or fail"},
        {"maps:\n  osm:\n    while_loading: later\n",
         "maps.osm.while_loading: expected wait, unavailable or fallback"}}) {
    absl::StatusOr<ServerConfig> config = ParseServerConfig(yaml, "t.yaml");
    ASSERT_FALSE(config.ok()) << yaml;
    EXPECT_TRUE(absl::StrContains(config.status().message(), message)) << config.status();
  }
}

TEST(ServerConfigTest, ReadsOsmRegionsByCityWithPathsRelativeToTheFile) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "maps:\n  osm:\n    regions:\n      PIT: /osm/pit.osm.pbf\n      MIA: /osm/mia.osm\n"
      "    memory_budget_mb: 64\n    preload: true\n    while_loading: fallback\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const map::RegionCacheOptions& osm = config->maps.osm;
  ASSERT_EQ(osm.regions.size(), 2u);
  EXPECT_EQ(osm.regions[0].name, "PIT");
  EXPECT_EQ(osm.regions[0].osm_path, "/osm/pit.osm.pbf");
  EXPECT_EQ(osm.regions[1].name, "MIA");
  EXPECT_EQ(osm.memory_budget_bytes, int64_t{64} << 20);
  EXPECT_TRUE(osm.preload);
  EXPECT_EQ(config->predictor.map_policy.while_osm_loading, WhileOsmLoading::kFallback);
  ExpectRoundTrip(*config);
}

TEST(ServerConfigTest, ReadsANamedRegionWithItsPinnedFrameBesideAv2Cities) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "maps:\n  osm:\n    regions:\n      PIT: /osm/pit.osm\n"
      "      liechtenstein:\n        file: /osm/li.osm.pbf\n"
      "        frame: {utm_zone: 32, origin_lat: 47.14, origin_lon: 9.52}\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const std::vector<map::RegionConfig>& regions = config->maps.osm.regions;
  ASSERT_EQ(regions.size(), 2u);
  EXPECT_FALSE(regions[0].frame.has_value()) << "an AV2 code takes its AV2 frame in the cache";
  EXPECT_EQ(regions[1].name, "liechtenstein");
  EXPECT_EQ(regions[1].osm_path, "/osm/li.osm.pbf");
  ASSERT_TRUE(regions[1].frame.has_value());
  EXPECT_EQ(regions[1].frame->utm_zone, 32);
  EXPECT_EQ(regions[1].frame->origin_lat_deg, 47.14);
  EXPECT_EQ(regions[1].frame->origin_lon_deg, 9.52);
  // 9.52 E lies 0.52 degrees east of zone 32's central meridian (9 E): easting about 539.4 km.
  EXPECT_NEAR(regions[1].frame->origin_easting_m, 539'430.0, 100.0);
  ExpectRoundTrip(*config);

  for (const char* bad :
       {"      li:\n        file: /x.osm\n        frame: {utm_zone: 61, origin_lat: 47, "
        "origin_lon: 9}\n",
        "      li:\n        file: /x.osm\n        frame: {utm_zone: 32, origin_lon: 9}\n",
        "      li:\n        frame: {utm_zone: 32, origin_lat: 47, origin_lon: 9}\n",
        "      li:\n        file: /x.osm\n        zone: 32\n"}) {
    const absl::StatusOr<ServerConfig> refused =
        ParseServerConfig(absl::StrCat("maps:\n  osm:\n    regions:\n", bad), "t.yaml");
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(refused.status().message().find("maps.osm.regions.li"), std::string::npos)
        << refused.status();
  }
}

TEST(ServerConfigTest, ReadsPreloadedLanelet2MapsEachBuiltInItsRegionsFrame) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "maps:\n  osm:\n    regions:\n      liechtenstein:\n        file: /osm/li.osm.pbf\n"
      "        frame: {utm_zone: 32, origin_lat: 47.14, origin_lon: 9.52}\n"
      "  lanelet2:\n    lane_subtypes: road,highway\n    max_piece_length_m: 60\n"
      "    maps:\n      vaduz-hd: {file: /l2/vaduz.osm, region: liechtenstein}\n"
      "      pit-log: {file: /l2/pit.osm, region: PIT}\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const Lanelet2Config& lanelet2 = config->maps.lanelet2;
  ASSERT_EQ(lanelet2.maps.size(), 2u);
  EXPECT_EQ(lanelet2.maps[0].name, "vaduz-hd");
  EXPECT_EQ(lanelet2.maps[0].file, "/l2/vaduz.osm");
  EXPECT_EQ(lanelet2.maps[1].region, "PIT");
  EXPECT_EQ(lanelet2.Options().lane_subtypes, (std::vector<std::string>{"road", "highway"}));
  EXPECT_EQ(lanelet2.Options().max_piece_length_m, 60.0);
  const map::RegionCacheOptions cache = config->maps.Lanelet2CacheOptions();
  ASSERT_EQ(cache.regions.size(), 2u);
  EXPECT_TRUE(cache.preload) << "preloaded maps load at start";
  EXPECT_TRUE(static_cast<bool>(cache.load));
  ASSERT_TRUE(cache.regions[0].frame.has_value());
  EXPECT_EQ(cache.regions[0].frame->origin_lat_deg, 47.14) << "liechtenstein's frame";
  ASSERT_TRUE(cache.regions[1].frame.has_value());
  EXPECT_EQ(cache.regions[1].frame->origin_easting_m,
            geo::FindAv2CityFrame("PIT")->origin_easting_m);
  ExpectRoundTrip(*config);

  EXPECT_TRUE(ServerConfig().maps.lanelet2.maps.empty()) << "none by default";
  EXPECT_EQ(ServerConfig().maps.lanelet2.Options().lane_subtypes,
            map::Lanelet2Options().lane_subtypes);
  for (const auto& [bad, message] : std::vector<std::pair<std::string, std::string>>{
           {"      x: {file: /a.osm, region: nowhere}\n",
            "\"nowhere\" is neither a region of maps.osm.regions nor an AV2 code"},
           {"      PIT: {file: /a.osm, region: PIT}\n", "an AV2 code names an OSM region"},
           {"      x: {file: /a.osm}\n", "maps.lanelet2.maps.x.region: required"},
           {"      x: /a.osm\n", "expected {file: FILE, region: REGION}"},
           {"      x: {file: /a.osm, region: PIT, frame: 1}\n", "frame"},
       }) {
    const absl::StatusOr<ServerConfig> refused =
        ParseServerConfig(absl::StrCat("maps:\n  lanelet2:\n    maps:\n", bad), "t.yaml");
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(refused.status().message().find(message), std::string::npos) << refused.status();
  }
  EXPECT_FALSE(ParseServerConfig("maps:\n  lanelet2:\n    lane_subtypes: \"\"\n", "t.yaml").ok());
}

// The deprecated predictor keys (deployed configs have them) keep their meaning.

TEST(ServerConfigTest, DeprecatedModelKeysStillDescribeTheModelWithOneDeprecationEach) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "predictor:\n  kind: hivt\n  name: h\n  version: \"7\"\n  weights: /models/w.pt\n"
      "  osm_weights: /models/osm.pt\n  no_map_weights: /models/none.pt\n  trained: true\n"
      "  map_radius_m: 125\n  osm_map_radius_m: 150\n"
      "  model:\n    embed_dim: 64\n    class_input: true\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const HivtPredictorOptions& hivt = config->predictor.hivt;
  ASSERT_TRUE(hivt.hd.stated_card.has_value());
  const model::ModelCard& hd = *hivt.hd.stated_card;
  EXPECT_EQ(hivt.hd.stated_weights, "/models/w.pt");
  EXPECT_EQ(hd.name, "h");
  EXPECT_EQ(hd.version, "7");
  EXPECT_TRUE(hd.trained);
  EXPECT_EQ(hd.map_source, "hd");
  EXPECT_EQ(hd.model.embed_dim, 64);
  EXPECT_TRUE(hd.model.class_input);
  EXPECT_EQ(hd.model.map_radius, 125.0) << "one radius for lanes and pairs";
  ASSERT_TRUE(hivt.osm.has_value() && hivt.osm->stated_card.has_value());
  EXPECT_EQ(hivt.osm->stated_weights, "/models/osm.pt");
  EXPECT_EQ(hivt.osm->stated_card->map_source, "osm");
  EXPECT_EQ(hivt.osm->stated_card->model.map_radius, 150.0);
  EXPECT_EQ(hivt.osm->stated_card->name, "h");
  ASSERT_TRUE(hivt.none.has_value() && hivt.none->stated_card.has_value());
  EXPECT_EQ(hivt.none->stated_weights, "/models/none.pt");
  EXPECT_EQ(hivt.none->stated_card->map_source, "none");
  EXPECT_EQ(hivt.none->stated_card->model.map_radius, 125.0);

  const std::pair<const char*, const char*> replaced[] = {
      {"predictor.name:", "predictor.models.hd"},
      {"predictor.version:", "predictor.models.hd"},
      {"predictor.weights:", "predictor.models.hd"},
      {"predictor.osm_weights:", "predictor.models.osm"},
      {"predictor.no_map_weights:", "predictor.models.none"},
      {"predictor.trained:", "predictor.models.hd"},
      {"predictor.map_radius_m:", "predictor.models.hd"},
      {"predictor.osm_map_radius_m:", "predictor.models.osm"},
      {"predictor.model:", "predictor.models.hd"},
  };
  ASSERT_EQ(config->deprecations.size(), std::size(replaced))
      << absl::StrJoin(config->deprecations, "\n");
  for (size_t i = 0; i < std::size(replaced); ++i) {
    EXPECT_TRUE(absl::StartsWith(config->deprecations[i], replaced[i].first))
        << config->deprecations[i];
    EXPECT_TRUE(absl::StrContains(config->deprecations[i], replaced[i].second))
        << config->deprecations[i];
  }
  ExpectRoundTrip(*config);
}

TEST(ServerConfigTest, DeprecatedWeightsAloneTakeThePlainDefaultsForTheRest) {
  absl::StatusOr<ServerConfig> config =
      ParseServerConfig("predictor:\n  weights: /models/w.pt\n", "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const HivtPredictorOptions& hivt = config->predictor.hivt;
  ASSERT_TRUE(hivt.hd.stated_card.has_value());
  const model::ModelCard& card = *hivt.hd.stated_card;
  EXPECT_EQ(card.name, "hivt");
  EXPECT_EQ(card.version, "0");
  EXPECT_FALSE(card.trained) << "trained only when the config says so";
  EXPECT_EQ(card.model.embed_dim, model::HivtOptions().embed_dim);
  EXPECT_EQ(card.model.class_input, model::HivtOptions().class_input);
  EXPECT_EQ(card.model.map_radius, 100.0);
  EXPECT_FALSE(hivt.osm.has_value()) << "not the bundled OSM model beside foreign HD weights";
  EXPECT_FALSE(hivt.none.has_value());
  EXPECT_EQ(config->deprecations.size(), 1u);
}

TEST(ServerConfigTest, DeprecatedOsmRadiusAloneServesOsmScenesFromTheHdWeightsAtThatRadius) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "predictor:\n  weights: /models/w.pt\n  map_radius_m: 100\n  osm_map_radius_m: 125\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  const HivtPredictorOptions& hivt = config->predictor.hivt;
  ASSERT_TRUE(hivt.osm.has_value() && hivt.osm->stated_card.has_value());
  EXPECT_EQ(hivt.osm->stated_weights, "/models/w.pt");
  EXPECT_EQ(hivt.osm->stated_card->model.map_radius, 125.0);
  EXPECT_EQ(hivt.hd.stated_card->model.map_radius, 100.0);
  EXPECT_FALSE(hivt.none.has_value());
  ExpectRoundTrip(*config);
}

TEST(ServerConfigTest, DeprecatedModelKeysWithoutWeightsAreIgnoredAndSaySo) {
  // deploy/server.yaml before model directories: it restated the bundled model.
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "predictor:\n  kind: hivt\n  name: hivt-64-av2-small\n  weights: \"\"\n  trained: true\n"
      "  device: cpu\n  map_radius_m: 100\n  osm_map_radius_m: 125\n"
      "  model:\n    embed_dim: 64\n",
      "t.yaml");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(ToYaml(*config), ToYaml(ServerConfig())) << "the bundled models serve";
  ASSERT_EQ(config->deprecations.size(), 6u) << absl::StrJoin(config->deprecations, "\n");
  for (const std::string& deprecation : config->deprecations) {
    EXPECT_TRUE(absl::StrContains(deprecation, "ignored")) << deprecation;
    EXPECT_TRUE(absl::StrContains(deprecation, "predictor.models")) << deprecation;
  }
}

TEST(ServerConfigTest, OnMissingMapFailAloneStillFailsAFailedForwardWithADeprecation) {
  absl::StatusOr<ServerConfig> implied =
      ParseServerConfig("predictor:\n  on_missing_map: fail\n", "t.yaml");
  ASSERT_TRUE(implied.ok()) << implied.status();
  EXPECT_EQ(implied->predictor.map_policy.on_missing_map, MissingMapPolicy::kFailedPrecondition);
  EXPECT_EQ(implied->predictor.hivt.on_model_failure, OnModelFailure::kFail);
  ASSERT_EQ(implied->deprecations.size(), 1u);
  EXPECT_TRUE(absl::StrContains(implied->deprecations[0], "predictor.on_model_failure: fail"))
      << implied->deprecations[0];

  absl::StatusOr<ServerConfig> stated = ParseServerConfig(
      "predictor:\n  on_missing_map: fail\n  on_model_failure: constant_velocity\n", "t.yaml");
  ASSERT_TRUE(stated.ok()) << stated.status();
  EXPECT_EQ(stated->predictor.hivt.on_model_failure, OnModelFailure::kConstantVelocity);
  EXPECT_TRUE(stated->deprecations.empty());
}

TEST(ServerConfigTest, RejectsDeprecatedWeightsBesideModelDirectories) {
  absl::StatusOr<ServerConfig> config = ParseServerConfig(
      "predictor:\n  weights: /models/w.pt\n  models:\n    hd: /models/hd\n", "t.yaml");
  ASSERT_FALSE(config.ok());
  EXPECT_TRUE(absl::StrContains(config.status().message(), "predictor.weights")) << config.status();
}

TEST(ServerConfigTest, SplitsHostAndPortAtTheLastColon) {
  EXPECT_EQ(SplitHostPort("127.0.0.1:50051").host, "127.0.0.1");
  EXPECT_EQ(SplitHostPort("127.0.0.1:50051").port, "50051");
  EXPECT_EQ(SplitHostPort("[::1]:0").host, "[::1]");
  EXPECT_EQ(SplitHostPort("[::1]:0").port, "0");
  EXPECT_EQ(SplitHostPort("localhost").host, "localhost");
  EXPECT_EQ(SplitHostPort("localhost").port, "");
}

}  // namespace
}  // namespace hivt::server
