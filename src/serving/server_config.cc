#include "serving/server_config.h"

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "common/config_reader.h"
#include "common/status_macros.h"

namespace hivt::serving {
namespace {

absl::StatusOr<ServerConfig> FromRoot(const ConfigNode& root) {
  ServerConfig config;
  HIVT_RETURN_IF_ERROR(root.CheckKeys({"server", "limits", "executor", "predictor"}));

  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> server, root.Child("server"));
  if (server) {
    HIVT_RETURN_IF_ERROR(server->CheckKeys(
        {"listen", "metrics_listen", "drain_timeout_s", "max_message_bytes", "log_level"}));
    HIVT_RETURN_IF_ERROR(server->Read("listen", &config.listen_address));
    HIVT_RETURN_IF_ERROR(server->Read("metrics_listen", &config.metrics_listen_address));
    double drain_s = absl::ToDoubleSeconds(config.drain_timeout);
    HIVT_RETURN_IF_ERROR(server->Read("drain_timeout_s", &drain_s));
    config.drain_timeout = absl::Seconds(drain_s);
    HIVT_RETURN_IF_ERROR(server->Read("max_message_bytes", &config.max_message_bytes));
    HIVT_RETURN_IF_ERROR(server->Read("log_level", &config.log_level));
  }
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> limits, root.Child("limits"));
  if (limits) {
    HIVT_RETURN_IF_ERROR(limits->CheckKeys({"max_scenes_per_request", "max_agents_per_scene"}));
    HIVT_RETURN_IF_ERROR(
        limits->Read("max_scenes_per_request", &config.limits.max_scenes_per_request));
    HIVT_RETURN_IF_ERROR(limits->Read("max_agents_per_scene", &config.limits.max_agents_per_scene));
  }
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> executor, root.Child("executor"));
  if (executor) {
    HIVT_RETURN_IF_ERROR(executor->CheckKeys({"worker_threads", "max_queued_requests"}));
    HIVT_RETURN_IF_ERROR(executor->Read("worker_threads", &config.executor.worker_threads));
    HIVT_RETURN_IF_ERROR(
        executor->Read("max_queued_requests", &config.executor.max_queued_requests));
  }
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> predictor, root.Child("predictor"));
  if (predictor) {
    HIVT_RETURN_IF_ERROR(predictor->CheckKeys({"kind"}));
    HIVT_RETURN_IF_ERROR(predictor->Read("kind", &config.predictor.kind));
  }
  HIVT_RETURN_IF_ERROR(config.Validate());
  return config;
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
  if (predictor.kind != "constant_velocity") {
    return absl::InvalidArgumentError(absl::StrCat("predictor.kind: unknown kind '", predictor.kind,
                                                   "' (this build serves: constant_velocity)"));
  }
  HIVT_RETURN_IF_ERROR(limits.Validate());
  return executor.Validate();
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

std::string ToYaml(const ServerConfig& config) {
  return absl::StrFormat(
      "server:\n"
      "  listen: \"%s\"\n"
      "  metrics_listen: \"%s\"\n"
      "  drain_timeout_s: %g\n"
      "  max_message_bytes: %d\n"
      "  log_level: %s\n"
      "limits:\n"
      "  max_scenes_per_request: %d\n"
      "  max_agents_per_scene: %d\n"
      "executor:\n"
      "  worker_threads: %d\n"
      "  max_queued_requests: %d\n"
      "predictor:\n"
      "  kind: %s\n",
      config.listen_address, config.metrics_listen_address,
      absl::ToDoubleSeconds(config.drain_timeout), config.max_message_bytes, config.log_level,
      config.limits.max_scenes_per_request, config.limits.max_agents_per_scene,
      config.executor.worker_threads, config.executor.max_queued_requests, config.predictor.kind);
}

}  // namespace hivt::serving
