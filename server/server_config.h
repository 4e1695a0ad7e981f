// ServerConfig: everything hivt-server reads from its YAML file, with the defaults that run the
// bundled models and data. Each library's options live next to the class that uses them; this
// file gathers them, and one table per section (server_config.cc) says each key's type, unit,
// meaning and bounds: it reads the file, prints --print-config and documents deploy/server.yaml.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/strings/str_join.h>
#include <absl/strings/string_view.h>
#include <absl/time/time.h>

#include "map/lanelet2_map.h"
#include "map/region_cache.h"
#include "scene/validation.h"
#include "service/session_options.h"
#include "service/transport_security.h"
#include "serving/batch_policy.h"
#include "serving/hivt_predictor.h"
#include "serving/map_resolver.h"

namespace hivt::server {

// The trained HiVT-64 model directories under AssetsDir()/models, one per map source
// (models/README.md): what a config serves unless its predictor section names models of its own.
serving::HivtPredictorOptions BundledHivtOptions();

// The region cache defaults with the OSM extracts under AssetsDir()/data/osm for the bundled
// cities (ATX, MIA, PIT): the regions served unless the config lists its own (maps.osm.regions).
map::RegionCacheOptions BundledOsmOptions();

// Process-wide execution settings, applied once by main (batching.prepare_threads,
// batching.intra_op_threads).
struct RuntimeOptions {
  int prepare_threads = 2;  // CPU threads for Prepare (map lookup, features)
  // libtorch intra-op threads per worker; 0 picks cores / workers, so workers × threads ≤ cores.
  int intra_op_threads = 0;

  // The intra-op thread count for `workers` batch workers on a machine with `cores` cores.
  int IntraOpThreads(int cores, int workers) const;
};

// The machine's cores as the standard library counts them (at least 1).
int HardwareCores();

struct PredictorConfig {
  std::string kind = "hivt";  // or "constant_velocity"
  // kind hivt: the model directories, device and model-failure policy.
  serving::HivtPredictorOptions hivt = BundledHivtOptions();
  serving::MapPolicy map_policy;  // predictor.on_missing_map, maps.osm.while_loading
};

// maps.lanelet2: how Lanelet2 maps are read (inline and preloaded), and the preloaded ones.
struct Lanelet2Config {
  struct Preloaded {
    std::string name;
    std::filesystem::path file;
    // An OSM region of maps.osm.regions or an AV2 code: the map is built in its frame, and a
    // scene naming the map is served in it.
    std::string region;
  };
  std::vector<Preloaded> maps;  // by name
  // Comma-separated lanelet subtypes that become lanes (map::Lanelet2Options::lane_subtypes).
  std::string lane_subtypes = absl::StrJoin(map::Lanelet2Options().lane_subtypes, ",");
  double max_piece_length_m = map::Lanelet2Options().max_piece_length_m;
  bool reload_on_change = true;

  map::Lanelet2Options Options() const;
};

struct MapsConfig {
  std::string hd_map_dir;  // every log_map_archive_*.json here is preloaded at start (pinned)
  int hd_memory_budget_mb = 256;  // parsed HD maps (inline ones with their JSON); inline: LRU
  map::RegionCacheOptions osm = BundledOsmOptions();  // OSM regions per city (maps.osm)
  Lanelet2Config lanelet2;

  // The cache of the preloaded Lanelet2 maps, each in its region's frame (loaded at start, off
  // the request path); NOT_FOUND-free: an unknown region was refused when the config was read.
  map::RegionCacheOptions Lanelet2CacheOptions() const;
};

struct ServerConfig {
  std::string listen_address = "127.0.0.1:50051";         // host:port; port 0 picks one
  std::string metrics_listen_address = "127.0.0.1:9464";  // Prometheus /metrics; port 0 picks one
  absl::Duration drain_timeout = absl::Seconds(10);       // SIGTERM: finish in-flight work
  int max_message_bytes = 16 << 20;                       // an inline HD map is a few MB
  // HTTP/2 streams one connection may have open; more wait in the client until one ends.
  int max_concurrent_streams = 256;
  service::TlsConfig tls;
  std::string log_level = "info";
  scene::ValidationLimits limits;
  serving::BatcherOptions batching;
  RuntimeOptions runtime;
  PredictorConfig predictor;
  MapsConfig maps;
  service::SessionOptions sessions;  // planner sessions (StreamForecasts)
  // What the file stated in a deprecated form, one message per key naming its replacement (main
  // logs them at warn). Not printed: the printed config states the meaning, not the old form.
  std::vector<std::string> deprecations;

  absl::Status Validate() const;
};

// Reads a YAML file (keys as in ToYaml's output); absent keys keep their defaults, unknown keys
// are errors that name the key path, and the deprecated predictor keys map to their replacements.
absl::StatusOr<ServerConfig> LoadServerConfig(const std::filesystem::path& path);
absl::StatusOr<ServerConfig> ParseServerConfig(const std::string& yaml, const std::string& name);

// The configuration as YAML, each key with its meaning as a comment (--print-config, and
// deploy/server.yaml for the defaults). Paths under `paths_relative_to` are printed relative to
// it, as a file there would name them; empty: as they are.
std::string ToYaml(const ServerConfig& config, const std::filesystem::path& paths_relative_to = {});

// "host:port" split at the last colon: "[::1]:50051" gives "[::1]" and "50051"; without a colon
// all of it is the host.
struct HostPort {
  std::string host;
  std::string port;
};
HostPort SplitHostPort(absl::string_view address);

}  // namespace hivt::server
