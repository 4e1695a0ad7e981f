// HivtServer: hivt-server's object graph and its life. Create builds it from a ServerConfig
// (metrics exposer, HD map store, OSM regions, map resolver and predictor, warmed up, the pools
// and the batcher, the gRPC services); Serve opens the port and reports SERVING; Drain stops
// gracefully within a deadline (docs/reliability.md). main keeps the flags, the stop signals and
// the exit codes, and applies the process-wide runtime (RuntimeOptions) before Create.
#pragma once

#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/synchronization/notification.h>
#include <absl/time/time.h>

#include "common/clock.h"
#include "server/server_config.h"

namespace grpc {
class HealthCheckServiceInterface;
class Server;
}  // namespace grpc
namespace prometheus {
class Exposer;
class Registry;
}  // namespace prometheus
namespace hivt::map {
class HdMapStore;
class RegionCache;
}  // namespace hivt::map
namespace hivt::serving {
class DynamicBatcher;
class Metrics;
class Predictor;
class ThreadPoolScheduler;
}  // namespace hivt::serving
namespace hivt::service {
class MapServiceImpl;
class ModelServiceImpl;
class SessionService;
class PredictionServiceImpl;
class RegionHealth;
}  // namespace hivt::service

namespace hivt::server {

// The name under which grpc.health.v1 reports the prediction service.
inline constexpr char kPredictionServiceName[] = "hivt.v1.PredictionService";

class HivtServer {
 public:
  // Everything but the gRPC port, the predictor warmed up. A step that fails logs one error line
  // naming it (metrics_listen_failed, hd_maps_failed, osm_regions_failed, lanelet2_maps_failed,
  // model_load_failed, warm_up_failed) and its status is returned.
  static absl::StatusOr<std::unique_ptr<HivtServer>> Create(const ServerConfig& config);
  HivtServer(const HivtServer&) = delete;
  HivtServer& operator=(const HivtServer&) = delete;
  ~HivtServer();

  // Opens the gRPC port, reports SERVING and logs server_started with the ports bound. Fails,
  // logged as tls_failed or listen_failed, when the port cannot be opened.
  absl::Status Serve();

  // The graceful stop: new calls are turned away, the calls in flight are answered by
  // `deadline` (UNAVAILABLE for those unfinished), then the pools stop. DEADLINE_EXCEEDED when
  // work was still running at `deadline` (every call has its answer): the pools may still be
  // stopping, so the process should end without waiting (destroying the server waits).
  absl::Status Drain(absl::Time deadline);

 private:
  explicit HivtServer(const ServerConfig& config);

  absl::Status StartMetrics();
  absl::Status LoadMaps();
  absl::Status LoadPredictor();
  void StartBatching();

  const ServerConfig config_;
  const int cores_;
  const int intra_op_threads_;
  std::shared_ptr<prometheus::Registry> registry_;
  std::unique_ptr<serving::Metrics> metrics_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  std::string metrics_address_;  // as bound (port 0 resolved)
  std::unique_ptr<map::HdMapStore> hd_maps_;
  std::unique_ptr<service::RegionHealth> region_health_;
  std::unique_ptr<map::RegionCache> osm_regions_;  // null without OSM regions
  std::vector<std::string> osm_region_names_;
  std::unique_ptr<service::RegionHealth> lanelet2_health_;
  std::unique_ptr<map::RegionCache> lanelet2_maps_;  // null without preloaded Lanelet2 maps
  std::vector<std::string> lanelet2_map_names_;
  std::unique_ptr<serving::MapResolver> map_resolver_;
  std::unique_ptr<serving::Predictor> predictor_;
  RealClock clock_;
  std::unique_ptr<serving::ThreadPoolScheduler> prepare_pool_;
  std::unique_ptr<serving::ThreadPoolScheduler> batch_pool_;
  std::unique_ptr<serving::DynamicBatcher> batcher_;
  std::unique_ptr<service::SessionService> sessions_;
  std::unique_ptr<service::PredictionServiceImpl> prediction_service_;
  std::unique_ptr<service::ModelServiceImpl> model_service_;
  std::unique_ptr<serving::ThreadPoolScheduler> region_loads_;
  std::unique_ptr<service::MapServiceImpl> map_service_;
  std::unique_ptr<grpc::Server> server_;
  grpc::HealthCheckServiceInterface* health_ = nullptr;  // server_'s
  // Stops the pools during Drain; joined by the destructor when the drain was cut short.
  absl::Notification pools_stopped_;
  std::thread pool_stopper_;
};

}  // namespace hivt::server
