#include "serving/server_config.h"

#include <algorithm>
#include <cmath>
#include <iterator>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "common/config_reader.h"
#include "common/paths.h"
#include "common/status_macros.h"

namespace hivt::serving {

HivtPredictorOptions BundledHivtOptions() {
  const std::filesystem::path models = AssetsDir() / "models";
  HivtPredictorOptions hivt;
  hivt.name = "hivt-64-av2-small";
  hivt.version = "1";
  hivt.weights_path = (models / "hivt64-hd/weights.pt").string();
  hivt.osm_weights_path = (models / "hivt64-osm/weights.pt").string();
  hivt.no_map_weights_path = (models / "hivt64-nomap/weights.pt").string();
  hivt.trained = true;
  hivt.model.embed_dim = 64;
  hivt.model.class_input = true;
  hivt.map_radius_m = 100.0;
  hivt.model.map_radius = hivt.map_radius_m;
  hivt.osm_map_radius_m = 125.0;  // the OSM weights learned the wider field
  return hivt;
}

map::RegionCacheOptions BundledOsmOptions() {
  const std::filesystem::path osm = AssetsDir() / "data/osm";
  map::RegionCacheOptions options;
  options.regions = {{"ATX", osm / "austin_downtown_2020-03.osm.pbf"},
                     {"MIA", osm / "mia_edgewater.navmap.osm"},
                     {"PIT", osm / "pit_bloomfield.navmap.osm"}};
  return options;
}

namespace {

// Reads an integer key into an int64 field.
absl::Status ReadInt64(const ConfigNode& node, absl::string_view key, int64_t* out) {
  int value = static_cast<int>(*out);
  HIVT_RETURN_IF_ERROR(node.Read(key, &value));
  *out = value;
  return absl::OkStatus();
}

// Weights of the config's own replace the bundled model whole: what describes the bundled weights
// (their name, the other map sources' weights, architecture, radii) goes back to the plain
// defaults, for the config to state; serving policies and limits stay.
void DescribeOwnWeights(const std::string& weights_path, HivtPredictorOptions& hivt) {
  const HivtPredictorOptions plain;
  hivt.name = plain.name;
  hivt.version = plain.version;
  hivt.weights_path = weights_path;
  hivt.osm_weights_path = plain.osm_weights_path;
  hivt.no_map_weights_path = plain.no_map_weights_path;
  hivt.trained = plain.trained;
  hivt.model = plain.model;
  hivt.map_radius_m = plain.map_radius_m;
  hivt.osm_map_radius_m = plain.osm_map_radius_m;
}

absl::Status ReadPredictor(const ConfigNode& node, PredictorConfig* config) {
  HIVT_RETURN_IF_ERROR(node.CheckKeys({"kind", "name", "version", "weights", "osm_weights",
                                       "no_map_weights", "trained", "device", "map_radius_m",
                                       "osm_map_radius_m", "on_missing_map", "model"}));
  HivtPredictorOptions& hivt = config->hivt;
  HIVT_RETURN_IF_ERROR(node.Read("kind", &config->kind));
  std::string weights;
  HIVT_RETURN_IF_ERROR(node.ReadPath("weights", &weights));
  if (!weights.empty()) DescribeOwnWeights(weights, hivt);
  HIVT_RETURN_IF_ERROR(node.Read("name", &hivt.name));
  HIVT_RETURN_IF_ERROR(node.Read("version", &hivt.version));
  HIVT_RETURN_IF_ERROR(node.ReadPath("osm_weights", &hivt.osm_weights_path));
  HIVT_RETURN_IF_ERROR(node.ReadPath("no_map_weights", &hivt.no_map_weights_path));
  HIVT_RETURN_IF_ERROR(node.Read("trained", &hivt.trained));
  HIVT_RETURN_IF_ERROR(node.Read("device", &hivt.model.device));
  HIVT_RETURN_IF_ERROR(node.Read("map_radius_m", &hivt.map_radius_m));
  HIVT_RETURN_IF_ERROR(node.Read("osm_map_radius_m", &hivt.osm_map_radius_m));
  hivt.model.map_radius = hivt.map_radius_m;  // one radius for selection and pairs (7.5)
  std::string on_missing_map =
      hivt.on_missing_map == MissingMapPolicy::kFallback ? "fallback" : "fail";
  HIVT_RETURN_IF_ERROR(node.Read("on_missing_map", &on_missing_map));
  if (on_missing_map != "fallback" && on_missing_map != "fail") {
    return absl::InvalidArgumentError(absl::StrCat(
        node.path(), ".on_missing_map: expected fallback or fail, got '", on_missing_map, "'"));
  }
  hivt.on_missing_map = on_missing_map == "fallback" ? MissingMapPolicy::kFallback
                                                     : MissingMapPolicy::kFailedPrecondition;
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> model, node.Child("model"));
  if (model) {
    HIVT_RETURN_IF_ERROR(model->CheckKeys(
        {"embed_dim", "historical_steps", "future_steps", "num_modes", "num_heads",
         "num_temporal_layers", "num_global_layers", "local_radius", "parallel", "class_input"}));
    model::HivtOptions& m = hivt.model;
    HIVT_RETURN_IF_ERROR(ReadInt64(*model, "embed_dim", &m.embed_dim));
    HIVT_RETURN_IF_ERROR(ReadInt64(*model, "historical_steps", &m.historical_steps));
    HIVT_RETURN_IF_ERROR(ReadInt64(*model, "future_steps", &m.future_steps));
    HIVT_RETURN_IF_ERROR(ReadInt64(*model, "num_modes", &m.num_modes));
    HIVT_RETURN_IF_ERROR(ReadInt64(*model, "num_heads", &m.num_heads));
    HIVT_RETURN_IF_ERROR(ReadInt64(*model, "num_temporal_layers", &m.num_temporal_layers));
    HIVT_RETURN_IF_ERROR(ReadInt64(*model, "num_global_layers", &m.num_global_layers));
    HIVT_RETURN_IF_ERROR(model->Read("local_radius", &m.local_radius));
    HIVT_RETURN_IF_ERROR(model->Read("parallel", &m.parallel));
    HIVT_RETURN_IF_ERROR(model->Read("class_input", &m.class_input));
  }
  return absl::OkStatus();
}

constexpr const char* kWhileLoadingNames[] = {"wait", "unavailable", "fallback"};

absl::Status ReadOsm(const ConfigNode& node, MapsConfig* maps, HivtPredictorOptions* hivt) {
  HIVT_RETURN_IF_ERROR(node.CheckKeys({"regions", "memory_budget_mb", "preload", "reload_on_change",
                                       "max_waiters", "while_loading"}));
  map::RegionCacheOptions& osm = maps->osm;
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> regions, node.Child("regions"));
  if (regions) {
    osm.regions.clear();  // the config's list replaces the bundled regions
    for (const std::string& city : regions->Keys()) {
      map::RegionConfig region;
      region.city_code = city;
      std::string path;
      HIVT_RETURN_IF_ERROR(regions->ReadPath(city, &path));
      region.osm_path = path;
      osm.regions.push_back(std::move(region));
    }
  }
  int budget_mb = static_cast<int>(osm.memory_budget_bytes >> 20);
  HIVT_RETURN_IF_ERROR(node.Read("memory_budget_mb", &budget_mb));
  if (budget_mb < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat(node.path(), ".memory_budget_mb: must be at least 1"));
  }
  osm.memory_budget_bytes = int64_t{budget_mb} << 20;
  HIVT_RETURN_IF_ERROR(node.Read("preload", &osm.preload));
  HIVT_RETURN_IF_ERROR(node.Read("reload_on_change", &osm.reload_on_change));
  HIVT_RETURN_IF_ERROR(node.Read("max_waiters", &osm.max_waiters));
  if (osm.max_waiters < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(node.path(), ".max_waiters: must not be negative (0: never wait)"));
  }
  std::string while_loading = kWhileLoadingNames[static_cast<int>(hivt->while_osm_loading)];
  HIVT_RETURN_IF_ERROR(node.Read("while_loading", &while_loading));
  for (int i = 0; i < 3; ++i) {
    if (while_loading == kWhileLoadingNames[i]) {
      hivt->while_osm_loading = static_cast<WhileOsmLoading>(i);
      return absl::OkStatus();
    }
  }
  return absl::InvalidArgumentError(
      absl::StrCat(node.path(), ".while_loading: expected wait, unavailable or fallback, got '",
                   while_loading, "'"));
}

constexpr const char* kTransportSecurityNames[] = {"", "plaintext", "tls", "mtls"};

absl::Status ReadTls(const ConfigNode& node, TlsConfig& tls) {
  HIVT_RETURN_IF_ERROR(node.CheckKeys({"mode", "cert_file", "key_file", "client_ca_file"}));
  std::string mode;
  HIVT_RETURN_IF_ERROR(node.Read("mode", &mode));
  if (!mode.empty()) {
    const auto* name =
        std::find(std::begin(kTransportSecurityNames) + 1, std::end(kTransportSecurityNames), mode);
    if (name == std::end(kTransportSecurityNames)) {
      return absl::InvalidArgumentError(
          absl::StrCat(node.path(), ".mode: expected plaintext, tls or mtls, got '", mode, "'"));
    }
    tls.mode = static_cast<TransportSecurity>(name - std::begin(kTransportSecurityNames));
  }
  HIVT_RETURN_IF_ERROR(node.ReadPath("cert_file", &tls.cert_file));
  HIVT_RETURN_IF_ERROR(node.ReadPath("key_file", &tls.key_file));
  return node.ReadPath("client_ca_file", &tls.client_ca_file);
}

// "127.0.0.1:50051", "localhost:0", "[::1]:50051".
bool IsLoopbackAddress(const std::string& address) {
  const std::string host = address.substr(0, address.rfind(':'));
  return host == "localhost" || host == "[::1]" || absl::StartsWith(host, "127.");
}

absl::StatusOr<ServerConfig> FromRoot(const ConfigNode& root) {
  ServerConfig config;
  HIVT_RETURN_IF_ERROR(root.CheckKeys({"server", "limits", "batching", "predictor", "maps"}));

  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> server, root.Child("server"));
  if (server) {
    HIVT_RETURN_IF_ERROR(
        server->CheckKeys({"listen", "metrics_listen", "drain_timeout_s", "max_message_bytes",
                           "max_concurrent_streams", "log_level", "tls"}));
    HIVT_RETURN_IF_ERROR(server->Read("listen", &config.listen_address));
    HIVT_RETURN_IF_ERROR(server->Read("metrics_listen", &config.metrics_listen_address));
    double drain_s = absl::ToDoubleSeconds(config.drain_timeout);
    HIVT_RETURN_IF_ERROR(server->Read("drain_timeout_s", &drain_s));
    config.drain_timeout = absl::Seconds(drain_s);
    HIVT_RETURN_IF_ERROR(server->Read("max_message_bytes", &config.max_message_bytes));
    HIVT_RETURN_IF_ERROR(server->Read("max_concurrent_streams", &config.max_concurrent_streams));
    HIVT_RETURN_IF_ERROR(server->Read("log_level", &config.log_level));
    HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> tls, server->Child("tls"));
    if (tls) HIVT_RETURN_IF_ERROR(ReadTls(*tls, config.tls));
  }
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> limits, root.Child("limits"));
  if (limits) {
    HIVT_RETURN_IF_ERROR(limits->CheckKeys(
        {"max_scenes_per_request", "max_agents_per_scene", "max_lane_segments_per_scene"}));
    HIVT_RETURN_IF_ERROR(limits->Read("max_lane_segments_per_scene",
                                      &config.predictor.hivt.max_lane_segments_per_scene));
    HIVT_RETURN_IF_ERROR(
        limits->Read("max_scenes_per_request", &config.limits.max_scenes_per_request));
    HIVT_RETURN_IF_ERROR(limits->Read("max_agents_per_scene", &config.limits.max_agents_per_scene));
  }
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> batching, root.Child("batching"));
  if (batching) {
    BatcherOptions& options = config.batching;
    HIVT_RETURN_IF_ERROR(batching->CheckKeys(
        {"max_batch_scenes", "max_batch_agents", "max_batch_lane_segments", "max_batch_delay_ms",
         "fairness_window_ms", "max_queued_scenes", "max_queued_agents", "max_queued_mb", "workers",
         "prepare_threads", "intra_op_threads"}));
    HIVT_RETURN_IF_ERROR(batching->Read("max_batch_scenes", &options.max_batch_scenes));
    HIVT_RETURN_IF_ERROR(batching->Read("max_batch_agents", &options.max_batch_agents));
    HIVT_RETURN_IF_ERROR(
        batching->Read("max_batch_lane_segments", &options.max_batch_lane_segments));
    double delay_ms = absl::ToDoubleMilliseconds(options.max_batch_delay);
    HIVT_RETURN_IF_ERROR(batching->Read("max_batch_delay_ms", &delay_ms));
    options.max_batch_delay = absl::Microseconds(std::llround(delay_ms * 1e3));
    double fairness_ms = absl::ToDoubleMilliseconds(options.fairness_window);
    HIVT_RETURN_IF_ERROR(batching->Read("fairness_window_ms", &fairness_ms));
    options.fairness_window = absl::Microseconds(std::llround(fairness_ms * 1e3));
    HIVT_RETURN_IF_ERROR(batching->Read("max_queued_scenes", &options.max_queued_scenes));
    HIVT_RETURN_IF_ERROR(batching->Read("max_queued_agents", &options.max_queued_agents));
    int queued_mb = static_cast<int>(options.max_queued_bytes >> 20);
    HIVT_RETURN_IF_ERROR(batching->Read("max_queued_mb", &queued_mb));
    options.max_queued_bytes = int64_t{queued_mb} << 20;
    HIVT_RETURN_IF_ERROR(batching->Read("workers", &options.workers));
    HIVT_RETURN_IF_ERROR(batching->Read("prepare_threads", &options.prepare_threads));
    HIVT_RETURN_IF_ERROR(batching->Read("intra_op_threads", &options.intra_op_threads));
  }
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> predictor, root.Child("predictor"));
  if (predictor) HIVT_RETURN_IF_ERROR(ReadPredictor(*predictor, &config.predictor));
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> maps, root.Child("maps"));
  if (maps) {
    HIVT_RETURN_IF_ERROR(maps->CheckKeys({"hd_map_dir", "hd_memory_budget_mb", "osm"}));
    HIVT_RETURN_IF_ERROR(maps->ReadPath("hd_map_dir", &config.maps.hd_map_dir));
    HIVT_RETURN_IF_ERROR(maps->Read("hd_memory_budget_mb", &config.maps.hd_memory_budget_mb));
    HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> osm, maps->Child("osm"));
    if (osm) HIVT_RETURN_IF_ERROR(ReadOsm(*osm, &config.maps, &config.predictor.hivt));
  }
  HIVT_RETURN_IF_ERROR(config.Validate());
  return config;
}

}  // namespace

namespace {

absl::Status ValidateTls(const TlsConfig& tls, const std::string& listen_address) {
  switch (tls.mode) {
    case TransportSecurity::kUnset:
      if (!IsLoopbackAddress(listen_address)) {
        return absl::InvalidArgumentError(absl::StrCat(
            "server.tls.mode: not set, and server.listen (", listen_address,
            ") is not a loopback address; set tls or mtls, or plaintext to serve unencrypted "
            "on purpose"));
      }
      [[fallthrough]];
    case TransportSecurity::kPlaintext:
      if (!tls.cert_file.empty() || !tls.key_file.empty() || !tls.client_ca_file.empty()) {
        return absl::InvalidArgumentError(
            "server.tls: certificate files given but mode is not tls or mtls");
      }
      return absl::OkStatus();
    case TransportSecurity::kTls:
    case TransportSecurity::kMutualTls:
      break;
  }
  if (tls.cert_file.empty()) {
    return absl::InvalidArgumentError("server.tls.cert_file: required for mode tls and mtls");
  }
  if (tls.key_file.empty()) {
    return absl::InvalidArgumentError("server.tls.key_file: required for mode tls and mtls");
  }
  if (tls.mode == TransportSecurity::kMutualTls && tls.client_ca_file.empty()) {
    return absl::InvalidArgumentError("server.tls.client_ca_file: required for mode mtls");
  }
  if (tls.mode == TransportSecurity::kTls && !tls.client_ca_file.empty()) {
    return absl::InvalidArgumentError(
        "server.tls.client_ca_file: only used with mode mtls (clients are not asked for "
        "certificates with tls)");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ServerConfig::Validate() const {
  if (listen_address.empty()) return absl::InvalidArgumentError("server.listen: empty");
  if (metrics_listen_address.empty()) {
    return absl::InvalidArgumentError("server.metrics_listen: empty");
  }
  if (drain_timeout < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("server.drain_timeout_s: must not be negative");
  }
  if (max_message_bytes < 1024) {
    return absl::InvalidArgumentError("server.max_message_bytes: must be at least 1024");
  }
  if (max_concurrent_streams < 1) {
    return absl::InvalidArgumentError("server.max_concurrent_streams: must be at least 1");
  }
  HIVT_RETURN_IF_ERROR(ValidateTls(tls, listen_address));
  if (predictor.kind != "constant_velocity" && predictor.kind != "hivt") {
    return absl::InvalidArgumentError(absl::StrCat("predictor.kind: unknown kind '", predictor.kind,
                                                   "' (constant_velocity or hivt)"));
  }
  if (predictor.kind == "hivt" && predictor.hivt.weights_path.empty()) {
    return absl::InvalidArgumentError("predictor.weights: required for kind hivt");
  }
  if (maps.hd_memory_budget_mb < 1) {
    return absl::InvalidArgumentError("maps.hd_memory_budget_mb: must be at least 1");
  }
  if (absl::Status status = maps.osm.Validate(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("maps.osm: ", status.message()));
  }
  HIVT_RETURN_IF_ERROR(limits.Validate());
  if (predictor.hivt.max_lane_segments_per_scene < 1) {
    return absl::InvalidArgumentError("limits.max_lane_segments_per_scene: must be at least 1");
  }
  HIVT_RETURN_IF_ERROR(batching.Validate());
  if (batching.max_queued_scenes < limits.max_scenes_per_request) {
    return absl::InvalidArgumentError(absl::StrCat(
        "batching.max_queued_scenes: must be at least limits.max_scenes_per_request (",
        limits.max_scenes_per_request, "), or the largest requests could never be admitted"));
  }
  // A request within the limits must fit the queue, or it could never be admitted and would be
  // told to retry forever.
  const int64_t largest_request_agents =
      int64_t{limits.max_scenes_per_request} * limits.max_agents_per_scene;
  if (batching.max_queued_agents < largest_request_agents) {
    return absl::InvalidArgumentError(
        absl::StrCat("batching.max_queued_agents: must be at least limits.max_scenes_per_request × "
                     "limits.max_agents_per_scene (",
                     largest_request_agents, "), or the largest requests could never be admitted"));
  }
  if (batching.max_queued_bytes < 4 * int64_t{max_message_bytes}) {
    return absl::InvalidArgumentError(absl::StrCat(
        "batching.max_queued_mb: must hold four requests of server.max_message_bytes (",
        max_message_bytes >> 20,
        " MiB each; a request takes up to about 3x its size once decoded)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<ServerConfig> LoadServerConfig(const std::filesystem::path& path) {
  HIVT_ASSIGN_OR_RETURN(ConfigNode root, ConfigNode::ParseFile(path));
  absl::StatusOr<ServerConfig> config = FromRoot(root);
  if (!config.ok()) {
    return absl::Status(config.status().code(),
                        absl::StrCat(path.string(), ": ", config.status().message()));
  }
  return config;
}

absl::StatusOr<ServerConfig> ParseServerConfig(const std::string& yaml, const std::string& name) {
  HIVT_ASSIGN_OR_RETURN(ConfigNode root, ConfigNode::ParseString(yaml, name));
  return FromRoot(root);
}

namespace {

std::string HivtYaml(const HivtPredictorOptions& hivt) {
  const model::HivtOptions& m = hivt.model;
  return absl::StrFormat(
      "  name: \"%s\"\n"
      "  version: \"%s\"\n"
      "  weights: \"%s\"\n"
      "  osm_weights: \"%s\"\n"
      "  no_map_weights: \"%s\"\n"
      "  trained: %s\n"
      "  device: %s\n"
      "  map_radius_m: %g\n"
      "  osm_map_radius_m: %g\n"
      "  on_missing_map: %s\n"
      "  model:\n"
      "    embed_dim: %d\n"
      "    historical_steps: %d\n"
      "    future_steps: %d\n"
      "    num_modes: %d\n"
      "    num_heads: %d\n"
      "    num_temporal_layers: %d\n"
      "    num_global_layers: %d\n"
      "    local_radius: %g\n"
      "    parallel: %s\n"
      "    class_input: %s\n",
      hivt.name, hivt.version, hivt.weights_path, hivt.osm_weights_path, hivt.no_map_weights_path,
      hivt.trained ? "true" : "false", m.device, hivt.map_radius_m, hivt.osm_map_radius_m,
      hivt.on_missing_map == MissingMapPolicy::kFallback ? "fallback" : "fail", m.embed_dim,
      m.historical_steps, m.future_steps, m.num_modes, m.num_heads, m.num_temporal_layers,
      m.num_global_layers, m.local_radius, m.parallel ? "true" : "false",
      m.class_input ? "true" : "false");
}

std::string OsmRegionsYaml(const map::RegionCacheOptions& osm) {
  if (osm.regions.empty()) return " {}";
  std::string yaml;
  for (const map::RegionConfig& region : osm.regions) {
    absl::StrAppend(&yaml, "\n      ", region.city_code, ": \"", region.osm_path.string(), "\"");
  }
  return yaml;
}

}  // namespace

const char* TransportSecurityName(TransportSecurity mode) {
  return mode == TransportSecurity::kUnset ? "plaintext"
                                           : kTransportSecurityNames[static_cast<int>(mode)];
}

std::string ToYaml(const ServerConfig& config) {
  return absl::StrFormat(
      "server:\n"
      "  listen: \"%s\"\n"
      "  metrics_listen: \"%s\"\n"
      "  drain_timeout_s: %g\n"
      "  max_message_bytes: %d\n"
      "  max_concurrent_streams: %d\n"
      "  log_level: %s\n"
      "  tls:\n"
      "    mode: %s\n"
      "    cert_file: \"%s\"\n"
      "    key_file: \"%s\"\n"
      "    client_ca_file: \"%s\"\n"
      "limits:\n"
      "  max_scenes_per_request: %d\n"
      "  max_agents_per_scene: %d\n"
      "  max_lane_segments_per_scene: %d\n"
      "batching:\n"
      "  max_batch_scenes: %d\n"
      "  max_batch_agents: %d\n"
      "  max_batch_lane_segments: %d\n"
      "  max_batch_delay_ms: %g\n"
      "  fairness_window_ms: %g\n"
      "  max_queued_scenes: %d\n"
      "  max_queued_agents: %d\n"
      "  max_queued_mb: %d\n"
      "  workers: %d\n"
      "  prepare_threads: %d\n"
      "  intra_op_threads: %d\n"
      "predictor:\n"
      "  kind: %s\n"
      "%s"
      "maps:\n"
      "  hd_map_dir: \"%s\"\n"
      "  hd_memory_budget_mb: %d\n"
      "  osm:\n"
      "    regions:%s\n"
      "    memory_budget_mb: %d\n"
      "    preload: %s\n"
      "    reload_on_change: %s\n"
      "    max_waiters: %d\n"
      "    while_loading: %s\n",
      config.listen_address, config.metrics_listen_address,
      absl::ToDoubleSeconds(config.drain_timeout), config.max_message_bytes,
      config.max_concurrent_streams, config.log_level, TransportSecurityName(config.tls.mode),
      config.tls.cert_file, config.tls.key_file, config.tls.client_ca_file,
      config.limits.max_scenes_per_request, config.limits.max_agents_per_scene,
      config.predictor.hivt.max_lane_segments_per_scene, config.batching.max_batch_scenes,
      config.batching.max_batch_agents, config.batching.max_batch_lane_segments,
      absl::ToDoubleMilliseconds(config.batching.max_batch_delay),
      absl::ToDoubleMilliseconds(config.batching.fairness_window),
      config.batching.max_queued_scenes, config.batching.max_queued_agents,
      static_cast<int>(config.batching.max_queued_bytes >> 20), config.batching.workers,
      config.batching.prepare_threads, config.batching.intra_op_threads, config.predictor.kind,
      config.predictor.kind == "hivt" ? HivtYaml(config.predictor.hivt) : std::string(),
      config.maps.hd_map_dir, config.maps.hd_memory_budget_mb, OsmRegionsYaml(config.maps.osm),
      static_cast<int>(config.maps.osm.memory_budget_bytes >> 20),
      config.maps.osm.preload ? "true" : "false",
      config.maps.osm.reload_on_change ? "true" : "false", config.maps.osm.max_waiters,
      kWhileLoadingNames[static_cast<int>(config.predictor.hivt.while_osm_loading)]);
}

}  // namespace hivt::serving
