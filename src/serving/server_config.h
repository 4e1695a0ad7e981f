// ServerConfig: everything hivt-server reads from its YAML file, with the defaults that run the
// embedded demo. Each library's options live next to the class that uses them.
#pragma once

#include <filesystem>
#include <string>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "map/region_cache.h"
#include "scene/validation.h"
#include "serving/batch_policy.h"
#include "serving/hivt_predictor.h"

namespace hivt::serving {

// The trained HiVT-64 under AssetsDir()/models (class input; HD, OSM and no-map weights, each
// with the receptive field it was trained at; models/README.md has their cards): what a config
// serves unless its predictor section names weights of its own.
HivtPredictorOptions BundledHivtOptions();

// The region cache defaults with the OSM extracts under AssetsDir()/data/osm for the bundled
// cities (ATX, MIA, PIT): the regions served unless the config lists its own (maps.osm.regions).
map::RegionCacheOptions BundledOsmOptions();

struct PredictorConfig {
  std::string kind = "hivt";                         // or "constant_velocity"
  HivtPredictorOptions hivt = BundledHivtOptions();  // kind hivt: weights, architecture, radius
};

struct MapsConfig {
  std::string hd_map_dir;  // every log_map_archive_*.json here is preloaded at start (pinned)
  int hd_memory_budget_mb = 256;  // parsed HD maps, pinned and inline; inline ones LRU-evicted
  // OSM regions per city (maps.osm; while_loading goes to hivt).
  map::RegionCacheOptions osm = BundledOsmOptions();
};

// How the gRPC port is secured (server.tls).
enum class TransportSecurity {
  kUnset,      // plaintext, allowed only on a loopback address: never exposed by omission
  kPlaintext,  // plaintext, deliberately (e.g. behind a TLS-terminating proxy)
  kTls,
  kMutualTls,  // clients must present a certificate signed by client_ca_file
};

// "plaintext" (also for kUnset: that is what it serves), "tls" or "mtls", as server.tls.mode reads.
const char* TransportSecurityName(TransportSecurity mode);

struct TlsConfig {
  TransportSecurity mode = TransportSecurity::kUnset;
  std::string cert_file;       // PEM certificate chain of the server
  std::string key_file;        // PEM private key
  std::string client_ca_file;  // mtls: PEM CAs the client certificates must chain to
};

struct ServerConfig {
  std::string listen_address = "127.0.0.1:50051";         // host:port; port 0 picks one
  std::string metrics_listen_address = "127.0.0.1:9464";  // Prometheus /metrics; port 0 picks one
  absl::Duration drain_timeout = absl::Seconds(10);       // SIGTERM: finish in-flight work
  int max_message_bytes = 16 << 20;                       // an inline HD map is a few MB
  // HTTP/2 streams one connection may have open; more wait in the client until one ends.
  int max_concurrent_streams = 256;
  TlsConfig tls;
  std::string log_level = "info";
  scene::ValidationLimits limits;
  BatcherOptions batching;
  PredictorConfig predictor;
  MapsConfig maps;

  absl::Status Validate() const;
};

// Reads a YAML file (keys as in ToYaml's output); absent keys keep their defaults, unknown keys
// are errors that name the key path.
absl::StatusOr<ServerConfig> LoadServerConfig(const std::filesystem::path& path);
absl::StatusOr<ServerConfig> ParseServerConfig(const std::string& yaml, const std::string& name);

// The effective configuration as YAML (for --print-config and as documentation).
std::string ToYaml(const ServerConfig& config);

}  // namespace hivt::serving
