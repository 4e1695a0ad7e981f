#include "server/server.h"

#include <algorithm>
#include <exception>
#include <utility>

#include <absl/memory/memory.h>
#include <absl/strings/str_cat.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <prometheus/exposer.h>
#include <prometheus/registry.h>
#include <spdlog/spdlog.h>

#include "common/status_macros.h"
#include "map/hd_map_store.h"
#include "map/region_cache.h"
#include "model/model_card.h"
#include "service/services.h"
#include "service/transport_security.h"
#include "serving/constant_velocity_predictor.h"
#include "serving/dynamic_batcher.h"
#include "serving/hivt_predictor.h"
#include "serving/metrics.h"
#include "serving/scheduler.h"

namespace hivt::server {
namespace {

// `address` with the port the listener bound when it asked for port 0, for the log.
std::string BoundAddress(const std::string& address, int bound_port) {
  const HostPort configured = SplitHostPort(address);
  if (configured.port != "0" || bound_port == 0) return address;
  return absl::StrCat(configured.host, ":", bound_port);
}

absl::StatusOr<std::unique_ptr<map::HdMapStore>> MakeHdMaps(const MapsConfig& maps) {
  map::HdMapStoreOptions options;
  options.memory_budget_bytes = int64_t{maps.hd_memory_budget_mb} << 20;
  absl::StatusOr<std::unique_ptr<map::HdMapStore>> store = map::HdMapStore::Create(options);
  if (store.ok() && !maps.hd_map_dir.empty()) {
    if (absl::Status status = (*store)->PreloadDirectory(maps.hd_map_dir); !status.ok()) {
      return status;
    }
  }
  return store;
}

// The model a hivt predictor serves by default (the hd one), named as the log names it before
// the model is loaded: its stated name and weights, or its directory's.
std::pair<std::string, std::string> DefaultModelOf(const serving::HivtPredictorOptions& hivt) {
  if (hivt.hd.stated_card) return {hivt.hd.stated_card->name, hivt.hd.stated_weights.string()};
  return {hivt.hd.dir.filename().string(), (hivt.hd.dir / model::kModelWeightsFile).string()};
}

absl::StatusOr<std::unique_ptr<serving::Predictor>> MakePredictor(
    const PredictorConfig& config, const serving::MapResolver& maps) {
  if (config.kind != "hivt") return std::make_unique<serving::ConstantVelocityPredictor>();
  absl::StatusOr<std::unique_ptr<serving::HivtPredictor>> hivt =
      serving::HivtPredictor::Create(config.hivt, maps);
  if (!hivt.ok()) {
    const auto [name, weights] = DefaultModelOf(config.hivt);
    spdlog::error("model_load_failed name={} weights={} status={}", name, weights,
                  hivt.status().ToString());
    return hivt.status();
  }
  for (const serving::PredictorInfo* model : (*hivt)->Models()) {
    if (model->kind != "hivt") continue;  // constant velocity, answering model failures
    spdlog::info("model_loaded name={} weights={} sha256={} device={} trained={}", model->name,
                 model->weights_path, model->weights_sha256, model->device, model->trained);
    if (!model->trained) {
      spdlog::warn("model_untrained name={}: forecasts come from untrained weights", model->name);
    }
  }
  return std::unique_ptr<serving::Predictor>(*std::move(hivt));
}

// Each loaded model runs once before the port opens, so health turns SERVING only for a model
// that answers, and the first caller does not pay for lazy initialisation.
absl::Status WarmUp(serving::Predictor& predictor) {
  const absl::Time started = absl::Now();
  if (absl::Status warm = predictor.WarmUp(); !warm.ok()) {
    spdlog::error("warm_up_failed predictor={} status={}", predictor.Info().name, warm.ToString());
    return warm;
  }
  spdlog::info("warm_up_done predictor={} seconds={:.3f}", predictor.Info().name,
               absl::ToDoubleSeconds(absl::Now() - started));
  return absl::OkStatus();
}

}  // namespace

HivtServer::HivtServer(const ServerConfig& config)
    : config_(config),
      cores_(HardwareCores()),
      intra_op_threads_(config.runtime.IntraOpThreads(cores_, config.batching.workers)) {}

HivtServer::~HivtServer() {
  if (pool_stopper_.joinable()) pool_stopper_.join();
}

absl::StatusOr<std::unique_ptr<HivtServer>> HivtServer::Create(const ServerConfig& config) {
  auto server = absl::WrapUnique(new HivtServer(config));
  HIVT_RETURN_IF_ERROR(server->StartMetrics());
  HIVT_RETURN_IF_ERROR(server->LoadMaps());
  HIVT_RETURN_IF_ERROR(server->LoadPredictor());
  server->StartBatching();
  return server;
}

absl::Status HivtServer::StartMetrics() {
  registry_ = std::make_shared<prometheus::Registry>();
  metrics_ = std::make_unique<serving::Metrics>(*registry_);
  try {
    exposer_ = std::make_unique<prometheus::Exposer>(config_.metrics_listen_address);
  } catch (const std::exception& error) {
    spdlog::error("metrics_listen_failed address={} error={}", config_.metrics_listen_address,
                  error.what());
    return absl::UnavailableError(absl::StrCat(config_.metrics_listen_address, ": ", error.what()));
  }
  exposer_->RegisterCollectable(registry_);
  const std::vector<int> ports = exposer_->GetListeningPorts();
  metrics_address_ = BoundAddress(config_.metrics_listen_address, ports.empty() ? 0 : ports[0]);
  return absl::OkStatus();
}

absl::Status HivtServer::LoadMaps() {
  absl::StatusOr<std::unique_ptr<map::HdMapStore>> hd_maps = MakeHdMaps(config_.maps);
  if (!hd_maps.ok()) {
    spdlog::error("hd_maps_failed status={}", hd_maps.status().ToString());
    return hd_maps.status();
  }
  hd_maps_ = *std::move(hd_maps);
  spdlog::info("hd_maps_ready dir={} maps={} resident_bytes={}", config_.maps.hd_map_dir,
               hd_maps_->GetStats().num_maps, hd_maps_->GetStats().resident_bytes);

  // OSM regions load on their own thread; health and metrics follow every load.
  region_health_ = std::make_unique<service::RegionHealth>(metrics_->ForRegions());
  serving::OsmRegionLookup osm_lookup;
  if (!config_.maps.osm.regions.empty()) {
    std::vector<std::string> names;
    for (const map::RegionConfig& region : config_.maps.osm.regions) names.push_back(region.name);
    metrics_->ForRegions().AddRegions(names);
    absl::StatusOr<std::unique_ptr<map::RegionCache>> cache =
        map::RegionCache::Create(config_.maps.osm, region_health_.get());
    if (!cache.ok()) {
      spdlog::error("osm_regions_failed status={}", cache.status().ToString());
      return cache.status();
    }
    osm_regions_ = *std::move(cache);
    for (const map::RegionStatus& region : osm_regions_->List()) {
      osm_region_names_.push_back(region.name);
      spdlog::info("osm_region name={} file={} utm_zone={} origin_lat={} origin_lon={} preload={}",
                   region.name, region.source_path.string(), region.frame.utm_zone,
                   region.frame.origin_lat_deg, region.frame.origin_lon_deg,
                   config_.maps.osm.preload);
    }
    osm_lookup = [cache = osm_regions_.get()](const std::string& region, absl::Time deadline) {
      return cache->Get(region, deadline);
    };
  }
  // Preloaded Lanelet2 maps: a region cache of their own, loaded at start off the request path.
  lanelet2_health_ =
      std::make_unique<service::RegionHealth>(metrics_->ForLanelet2Maps(), "lanelet2");
  serving::Lanelet2Maps lanelet2;
  lanelet2.options = config_.maps.lanelet2.Options();
  if (!config_.maps.lanelet2.maps.empty()) {
    std::vector<std::string> names;
    for (const auto& preloaded : config_.maps.lanelet2.maps) names.push_back(preloaded.name);
    metrics_->ForLanelet2Maps().AddRegions(names);
    absl::StatusOr<std::unique_ptr<map::RegionCache>> cache =
        map::RegionCache::Create(config_.maps.Lanelet2CacheOptions(), lanelet2_health_.get());
    if (!cache.ok()) {
      spdlog::error("lanelet2_maps_failed status={}", cache.status().ToString());
      return cache.status();
    }
    lanelet2_maps_ = *std::move(cache);
    for (const auto& preloaded : config_.maps.lanelet2.maps) {
      lanelet2_map_names_.push_back(preloaded.name);
      spdlog::info("lanelet2_map name={} file={} region={}", preloaded.name,
                   preloaded.file.string(), preloaded.region);
    }
    lanelet2.preloaded = [cache = lanelet2_maps_.get()](const std::string& name,
                                                        absl::Time deadline) {
      return cache->Get(name, deadline);
    };
  }
  map_resolver_ = std::make_unique<serving::MapResolver>(
      config_.predictor.map_policy, *hd_maps_, std::move(osm_lookup), &metrics_->ForInlineMaps(),
      std::move(lanelet2));
  return absl::OkStatus();
}

absl::Status HivtServer::LoadPredictor() {
  HIVT_ASSIGN_OR_RETURN(predictor_, MakePredictor(config_.predictor, *map_resolver_));
  HIVT_RETURN_IF_ERROR(WarmUp(*predictor_));
  if (config_.batching.workers * intra_op_threads_ > cores_) {
    spdlog::warn("batching_oversubscribed workers={} intra_op_threads={} cores={}",
                 config_.batching.workers, intra_op_threads_, cores_);
  }
  return absl::OkStatus();
}

// One batcher per model and device: a CPU pool for Prepare and timers, a worker pool that runs
// at most `workers` batches at once (each forward on intra_op_threads libtorch threads).
void HivtServer::StartBatching() {
  prepare_pool_ =
      std::make_unique<serving::ThreadPoolScheduler>("prepare", config_.runtime.prepare_threads);
  batch_pool_ = std::make_unique<serving::ThreadPoolScheduler>("batch", config_.batching.workers);
  batcher_ = std::make_unique<serving::DynamicBatcher>(
      *predictor_, config_.batching, *prepare_pool_, *batch_pool_, clock_,
      metrics_->ForBatcher(predictor_->Info().name, predictor_->Info().device));
  sessions_ = std::make_unique<service::SessionService>(config_.sessions, *batcher_, hd_maps_.get(),
                                                        *prepare_pool_, config_.limits, *metrics_,
                                                        osm_regions_.get());
  prediction_service_ = std::make_unique<service::PredictionServiceImpl>(
      *batcher_, predictor_->Info(), config_.limits, *metrics_, config_.max_message_bytes,
      sessions_.get(), osm_regions_.get());
  model_service_ = std::make_unique<service::ModelServiceImpl>(predictor_->Models(), *metrics_);
  region_loads_ = std::make_unique<serving::ThreadPoolScheduler>("region-load", 1);
  map_service_ = std::make_unique<service::MapServiceImpl>(osm_regions_.get(), *region_loads_,
                                                           *metrics_, lanelet2_maps_.get());
}

absl::Status HivtServer::Serve() {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials =
      service::ListenCredentials(config_.tls);
  if (!credentials.ok()) {
    spdlog::error("tls_failed error=\"server.tls: {}\"",
                  std::string(credentials.status().message()));
    return credentials.status();
  }
  grpc::ServerBuilder builder;
  int bound_port = 0;
  builder.AddListeningPort(config_.listen_address, *credentials, &bound_port);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, config_.max_concurrent_streams);
  builder.SetMaxReceiveMessageSize(config_.max_message_bytes);
  builder.SetMaxSendMessageSize(config_.max_message_bytes);
  builder.RegisterService(prediction_service_.get());
  builder.RegisterService(model_service_.get());
  builder.RegisterService(map_service_.get());
  server_ = builder.BuildAndStart();
  if (server_ == nullptr || bound_port == 0) {
    spdlog::error("listen_failed address={}", config_.listen_address);
    return absl::UnavailableError(absl::StrCat("cannot listen on ", config_.listen_address));
  }
  health_ = server_->GetHealthCheckService();
  // "" (the server) and the prediction service by name; each OSM region as its load allows.
  health_->SetServingStatus(true);
  health_->SetServingStatus(kPredictionServiceName, true);
  region_health_->Attach(health_, osm_region_names_);
  lanelet2_health_->Attach(health_, lanelet2_map_names_);
  spdlog::info(
      "server_started listen={}:{} metrics={} predictor={} workers={} intra_op_threads={} "
      "max_batch_scenes={} max_batch_delay_ms={} tls={}",
      SplitHostPort(config_.listen_address).host, bound_port, metrics_address_,
      predictor_->Info().name, config_.batching.workers, intra_op_threads_,
      config_.batching.max_batch_scenes,
      absl::ToDoubleMilliseconds(config_.batching.max_batch_delay),
      service::TransportSecurityName(config_.tls.mode));
  return absl::OkStatus();
}

absl::Status HivtServer::Drain(absl::Time deadline) {
  const absl::Duration drain_timeout = std::max(absl::ZeroDuration(), deadline - absl::Now());
  // gRPC's Shutdown cancels calls its transport holds that no handler thread has taken yet; the
  // callers sent those before the signal and would see CANCELLED, which they do not retry. So
  // first the batcher turns new work away with UNAVAILABLE (health then reads NOT_SERVING), and
  // for a moment (a tenth of the drain, at most a second) handlers still take what has arrived:
  // in-flight calls run on, new ones are answered UNAVAILABLE and their callers go elsewhere.
  // Sessions answer the frame they are forecasting and end UNAVAILABLE: their planners reconnect
  // elsewhere with replay.
  sessions_->BeginDrain();
  batcher_->BeginDrain();
  health_->SetServingStatus(false);
  absl::SleepFor(std::min(absl::Seconds(1), drain_timeout / 10));
  // The batcher answers what is still outstanding a little before the drain deadline
  // (UNAVAILABLE), so that those answers are sent before gRPC's Shutdown cancels whatever is
  // left at the deadline itself; Shutdown returns once every call is done.
  const absl::Time answer_by = deadline - std::min(absl::Milliseconds(500), drain_timeout / 10);
  std::thread grpc_shutdown([&] { server_->Shutdown(absl::ToChronoTime(deadline)); });
  batcher_->Drain(answer_by);
  grpc_shutdown.join();
  server_->Wait();
  // Every call is answered. A batch (or a prepare waiting on a map) may still be running; the
  // pools are stopped within what is left of the drain, and past it the caller ends the process
  // without waiting for them (nothing is left to answer or to save).
  // A prepare thread waiting for an OSM load would hold prepare_pool_->Stop() until its call's
  // deadline: the cache ends such waits first.
  if (osm_regions_ != nullptr) osm_regions_->Shutdown();
  if (lanelet2_maps_ != nullptr) lanelet2_maps_->Shutdown();
  pool_stopper_ = std::thread([this] {
    batch_pool_->Stop();
    prepare_pool_->Stop();
    region_loads_->Stop();
    pools_stopped_.Notify();
  });
  if (!pools_stopped_.WaitForNotificationWithDeadline(deadline)) {
    return absl::DeadlineExceededError(
        "work still running at the drain deadline; every call was answered");
  }
  pool_stopper_.join();
  // Their loaders report to the health service, which goes with the server.
  osm_regions_.reset();
  lanelet2_maps_.reset();
  return absl::OkStatus();
}

}  // namespace hivt::server
