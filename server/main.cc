// hivt-server: flags -> config -> object graph -> serve -> graceful stop on SIGTERM/SIGINT.
#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <memory>
#include <thread>

#include <CLI/CLI.hpp>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_split.h>
#include <absl/synchronization/notification.h>
#include <absl/time/clock.h>
#include <fcntl.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <prometheus/exposer.h>
#include <prometheus/registry.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include "common/clock.h"
#include "map/hd_map_store.h"
#include "map/region_cache.h"
#include "service/services.h"
#include "service/transport_security.h"
#include "serving/constant_velocity_predictor.h"
#include "serving/dynamic_batcher.h"
#include "serving/hivt_predictor.h"
#include "serving/metrics.h"
#include "serving/scheduler.h"
#include "serving/server_config.h"

namespace {

// The name under which grpc.health.v1 reports the prediction service.
constexpr char kPredictionServiceName[] = "hivt.v1.PredictionService";

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;
// The drain was cut short: drain_timeout_s passed with a batch or a map load still running (every
// call had its answer, UNAVAILABLE for those still outstanding), or a second SIGTERM/SIGINT
// came (the process exits at once; open calls get no answer).
constexpr int kExitDrainCut = 3;
// Written to the stop-signal pipe by the server itself: stop watching for a second signal.
constexpr unsigned char kStopWatching = 0;

struct Flags {
  std::string config_path;
  std::string listen;
  std::string metrics_listen;
  std::string log_level;
  std::string predictor_kind;
  bool print_config = false;
};

// The write end of the stop-signal pipe; the handler only writes the signal number to it.
int stop_pipe[2] = {-1, -1};

void ForwardStopSignal(int signal_number) {
  const int saved_errno = errno;
  const unsigned char byte = static_cast<unsigned char>(signal_number);
  (void)!write(stop_pipe[1], &byte, 1);
  errno = saved_errno;
}

absl::Status InstallStopSignalPipe() {
  if (pipe2(stop_pipe, O_CLOEXEC) != 0) return absl::InternalError("pipe2 failed");
  struct sigaction action {};
  action.sa_handler = ForwardStopSignal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  if (sigaction(SIGTERM, &action, nullptr) != 0 || sigaction(SIGINT, &action, nullptr) != 0) {
    return absl::InternalError("sigaction failed");
  }
  return absl::OkStatus();
}

// Blocks until SIGTERM or SIGINT arrives; returns which (or kStopWatching).
int WaitForStopSignal() {
  unsigned char byte = 0;
  for (;;) {
    const ssize_t got = read(stop_pipe[0], &byte, 1);
    if (got == 1) return byte;
    if (got < 0 && errno == EINTR) continue;
    return SIGTERM;  // the pipe broke: stop rather than serve without a way to stop
  }
}

// Host and port parts of "host:port", to log the ports actually bound when 0 was asked for.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> ListenCredentials(
    const hivt::serving::TlsConfig& tls) {
  switch (tls.mode) {
    case hivt::serving::TransportSecurity::kUnset:
    case hivt::serving::TransportSecurity::kPlaintext:
      return grpc::InsecureServerCredentials();
    case hivt::serving::TransportSecurity::kTls:
      return hivt::service::MakeServerCredentials({tls.cert_file, tls.key_file, {}});
    case hivt::serving::TransportSecurity::kMutualTls:
      return hivt::service::MakeServerCredentials(
          {tls.cert_file, tls.key_file, tls.client_ca_file});
  }
  return absl::InternalError("unknown transport security mode");
}

std::string HostOf(const std::string& address) {
  const size_t colon = address.rfind(':');
  return colon == std::string::npos ? address : address.substr(0, colon);
}
std::string PortOf(const std::string& address) {
  const size_t colon = address.rfind(':');
  return colon == std::string::npos ? "" : address.substr(colon + 1);
}

// Ends the process now: no destructor runs, so no thread still inside a batch or a map load is
// waited for. The log is flushed first.
[[noreturn]] void ExitNow(int code) {
  spdlog::default_logger()->flush();
  std::fflush(nullptr);
  _exit(code);
}

int Run(const Flags& flags) {
  absl::StatusOr<hivt::serving::ServerConfig> loaded =
      flags.config_path.empty() ? hivt::serving::ServerConfig()
                                : hivt::serving::LoadServerConfig(flags.config_path);
  if (!loaded.ok()) {
    spdlog::error("config_failed status={}", loaded.status().ToString());
    return kExitFailure;
  }
  hivt::serving::ServerConfig config = *std::move(loaded);
  if (!flags.listen.empty()) config.listen_address = flags.listen;
  if (!flags.metrics_listen.empty()) config.metrics_listen_address = flags.metrics_listen;
  if (!flags.log_level.empty()) config.log_level = flags.log_level;
  if (!flags.predictor_kind.empty()) config.predictor.kind = flags.predictor_kind;
  if (absl::Status status = config.Validate(); !status.ok()) {
    spdlog::error("config_failed status={}", status.ToString());
    return kExitFailure;
  }
  spdlog::set_level(spdlog::level::from_str(config.log_level));
  if (flags.print_config) {
    std::fputs(hivt::serving::ToYaml(config).c_str(), stdout);
    return kExitOk;
  }

  // Libraries start threads before main (OpenBLAS's pool), so a stop signal may land on any
  // thread: a handler forwards it through a pipe to this one.
  if (absl::Status status = InstallStopSignalPipe(); !status.ok()) {
    spdlog::error("signal_setup_failed status={}", status.ToString());
    return kExitFailure;
  }

  auto registry = std::make_shared<prometheus::Registry>();
  hivt::serving::Metrics metrics(*registry);
  std::unique_ptr<prometheus::Exposer> exposer;
  try {
    exposer = std::make_unique<prometheus::Exposer>(config.metrics_listen_address);
  } catch (const std::exception& error) {
    spdlog::error("metrics_listen_failed address={} error={}", config.metrics_listen_address,
                  error.what());
    return kExitFailure;
  }
  exposer->RegisterCollectable(registry);
  std::string metrics_address = config.metrics_listen_address;
  if (PortOf(metrics_address) == "0") {
    const std::vector<int> ports = exposer->GetListeningPorts();
    if (!ports.empty()) metrics_address = absl::StrCat(HostOf(metrics_address), ":", ports[0]);
  }

  // One batcher per model and device: a CPU pool for Prepare and timers, a worker pool that runs
  // at most `workers` batches at once. Torch-backed predictors take IntraOpThreads(cores).
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int intra_op_threads = config.batching.IntraOpThreads(cores);

  hivt::map::HdMapStoreOptions store_options;
  store_options.memory_budget_bytes = int64_t{config.maps.hd_memory_budget_mb} << 20;
  absl::StatusOr<std::unique_ptr<hivt::map::HdMapStore>> hd_maps =
      hivt::map::HdMapStore::Create(store_options);
  if (hd_maps.ok() && !config.maps.hd_map_dir.empty()) {
    if (absl::Status status = (*hd_maps)->PreloadDirectory(config.maps.hd_map_dir); !status.ok()) {
      hd_maps = status;
    }
  }
  if (!hd_maps.ok()) {
    spdlog::error("hd_maps_failed status={}", hd_maps.status().ToString());
    return kExitFailure;
  }
  spdlog::info("hd_maps_ready dir={} maps={} resident_bytes={}", config.maps.hd_map_dir,
               (*hd_maps)->GetStats().num_maps, (*hd_maps)->GetStats().resident_bytes);

  // OSM regions load on their own thread; health and metrics follow every load.
  hivt::service::RegionHealth region_health(metrics.ForRegions());
  std::unique_ptr<hivt::map::RegionCache> osm_regions;
  hivt::serving::OsmRegionLookup osm_lookup;
  std::vector<std::string> osm_cities;
  if (!config.maps.osm.regions.empty()) {
    absl::StatusOr<std::unique_ptr<hivt::map::RegionCache>> cache =
        hivt::map::RegionCache::Create(config.maps.osm, &region_health);
    if (!cache.ok()) {
      spdlog::error("osm_regions_failed status={}", cache.status().ToString());
      return kExitFailure;
    }
    osm_regions = *std::move(cache);
    for (const hivt::map::RegionStatus& region : osm_regions->List()) {
      osm_cities.push_back(region.city_code);
      spdlog::info("osm_region city={} file={} preload={}", region.city_code,
                   region.source_path.string(), config.maps.osm.preload);
    }
    osm_lookup = [cache = osm_regions.get()](hivt::scene::City city, absl::Time deadline) {
      return cache->Get(std::string(hivt::scene::CityCode(city)), deadline);
    };
  }

  std::unique_ptr<hivt::serving::Predictor> predictor_holder;
  if (config.predictor.kind == "hivt") {
    hivt::serving::HivtPredictorOptions options = config.predictor.hivt;
    options.model.intra_op_threads = intra_op_threads;
    absl::StatusOr<std::unique_ptr<hivt::serving::HivtPredictor>> hivt =
        hivt::serving::HivtPredictor::Create(options, **hd_maps, osm_lookup);
    if (!hivt.ok()) {
      spdlog::error("model_load_failed name={} weights={} status={}", options.name,
                    options.weights_path, hivt.status().ToString());
      return kExitFailure;
    }
    spdlog::info("model_loaded name={} weights={} sha256={} device={} trained={}", options.name,
                 options.weights_path, (*hivt)->Info().weights_sha256, (*hivt)->Info().device,
                 (*hivt)->Info().trained);
    if (!(*hivt)->Info().trained) {
      spdlog::warn("model_untrained name={}: forecasts come from untrained weights", options.name);
    }
    predictor_holder = *std::move(hivt);
  } else {
    predictor_holder = std::make_unique<hivt::serving::ConstantVelocityPredictor>();
  }
  hivt::serving::Predictor& predictor = *predictor_holder;
  // Each loaded model runs once before the port opens, so health turns SERVING only for a model
  // that answers, and the first caller does not pay for lazy initialisation.
  const absl::Time warm_up_started = absl::Now();
  if (absl::Status warm = predictor.WarmUp(); !warm.ok()) {
    spdlog::error("warm_up_failed predictor={} status={}", predictor.Info().name, warm.ToString());
    return kExitFailure;
  }
  spdlog::info("warm_up_done predictor={} seconds={:.3f}", predictor.Info().name,
               absl::ToDoubleSeconds(absl::Now() - warm_up_started));
  if (config.batching.workers * intra_op_threads > cores) {
    spdlog::warn("batching_oversubscribed workers={} intra_op_threads={} cores={}",
                 config.batching.workers, intra_op_threads, cores);
  }
  hivt::RealClock clock;
  hivt::serving::ThreadPoolScheduler prepare_pool("prepare", config.batching.prepare_threads);
  hivt::serving::ThreadPoolScheduler batch_pool("batch", config.batching.workers);
  hivt::serving::DynamicBatcher batcher(
      predictor, config.batching, prepare_pool, batch_pool, clock,
      metrics.ForBatcher(predictor.Info().name, predictor.Info().device));
  hivt::service::PredictionServiceImpl prediction_service(batcher, predictor.Info(), config.limits,
                                                          metrics, config.max_message_bytes);
  hivt::service::ModelServiceImpl model_service({&predictor.Info()}, metrics);
  hivt::serving::ThreadPoolScheduler region_loads("region-load", 1);
  hivt::service::MapServiceImpl map_service(osm_regions.get(), region_loads, metrics);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> credentials =
      ListenCredentials(config.tls);
  if (!credentials.ok()) {
    spdlog::error("tls_failed error=\"server.tls: {}\"",
                  std::string(credentials.status().message()));
    return kExitFailure;
  }
  grpc::ServerBuilder builder;
  int bound_port = 0;
  builder.AddListeningPort(config.listen_address, *credentials, &bound_port);
  builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, config.max_concurrent_streams);
  builder.SetMaxReceiveMessageSize(config.max_message_bytes);
  builder.SetMaxSendMessageSize(config.max_message_bytes);
  builder.RegisterService(&prediction_service);
  builder.RegisterService(&model_service);
  builder.RegisterService(&map_service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || bound_port == 0) {
    spdlog::error("listen_failed address={}", config.listen_address);
    return kExitFailure;
  }
  grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
  // "" (the server) and the prediction service by name; each OSM city as its region allows.
  health->SetServingStatus(true);
  health->SetServingStatus(kPredictionServiceName, true);
  region_health.Attach(health, osm_cities);
  spdlog::info(
      "server_started listen={}:{} metrics={} predictor={} workers={} intra_op_threads={} "
      "max_batch_scenes={} max_batch_delay_ms={} tls={}",
      HostOf(config.listen_address), bound_port, metrics_address, predictor.Info().name,
      config.batching.workers, intra_op_threads, config.batching.max_batch_scenes,
      absl::ToDoubleMilliseconds(config.batching.max_batch_delay),
      hivt::serving::TransportSecurityName(config.tls.mode));

  const int signal_number = WaitForStopSignal();
  spdlog::info("shutdown_started signal={} drain_timeout_s={}", signal_number,
               absl::ToDoubleSeconds(config.drain_timeout));
  const absl::Time drain_deadline = absl::Now() + config.drain_timeout;
  // A second SIGTERM or SIGINT ends the drain at once.
  std::thread second_signal([] {
    const int second = WaitForStopSignal();
    if (second == kStopWatching) return;
    spdlog::warn("shutdown_forced signal={} exit_code={}", second, kExitDrainCut);
    ExitNow(kExitDrainCut);
  });
  // gRPC's Shutdown cancels calls its transport holds that no handler thread has taken yet; the
  // callers sent those before the signal and would see CANCELLED, which they do not retry. So
  // first the batcher turns new work away with UNAVAILABLE (health then reads NOT_SERVING), and
  // for a moment (a tenth of the drain, at most a second) handlers still take what has arrived:
  // in-flight calls run on, new ones are answered UNAVAILABLE and their callers go elsewhere.
  batcher.BeginDrain();
  health->SetServingStatus(false);
  absl::SleepFor(std::min(absl::Seconds(1), config.drain_timeout / 10));
  // The batcher answers what is still outstanding a little before the drain deadline
  // (UNAVAILABLE), so that those answers are sent before gRPC's Shutdown cancels whatever is
  // left at the deadline itself; Shutdown returns once every call is done.
  const absl::Time answer_by =
      drain_deadline - std::min(absl::Milliseconds(500), config.drain_timeout / 10);
  std::thread grpc_shutdown([&] { server->Shutdown(absl::ToChronoTime(drain_deadline)); });
  batcher.Drain(answer_by);
  grpc_shutdown.join();
  server->Wait();
  // Every call is answered. A batch (or a prepare waiting on a map) may still be running; the
  // pools are stopped within what is left of the drain, and past it the process exits without
  // waiting for them (nothing is left to answer or to save).
  absl::Notification stopped;
  // A prepare thread waiting for an OSM load would hold prepare_pool.Stop() until its call's
  // deadline: the cache ends such waits first.
  if (osm_regions != nullptr) osm_regions->Shutdown();
  std::thread stop_pools([&] {
    batch_pool.Stop();
    prepare_pool.Stop();
    region_loads.Stop();
    stopped.Notify();
  });
  if (!stopped.WaitForNotificationWithDeadline(drain_deadline)) {
    spdlog::warn(
        "shutdown_cut drain_timeout_s={} reason=\"work still running at the drain "
        "deadline; every call was answered\" exit_code={}",
        absl::ToDoubleSeconds(config.drain_timeout), kExitDrainCut);
    ExitNow(kExitDrainCut);
  }
  stop_pools.join();
  const unsigned char stop_watching = kStopWatching;
  (void)!write(stop_pipe[1], &stop_watching, 1);
  second_signal.join();
  osm_regions.reset();  // its loader reports to the health service, which goes with the server
  spdlog::info("shutdown_done");
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_default_logger(spdlog::stderr_color_mt("hivt-server"));
  Flags flags;
  CLI::App app{"hivt-server: HiVT trajectory forecasts over gRPC"};
  app.set_version_flag("--version", std::string(HIVT_VERSION));
  app.add_option("--config", flags.config_path, "YAML config file (default: embedded defaults)")
      ->check(CLI::ExistingFile);
  app.add_option("--listen", flags.listen, "gRPC listen address HOST:PORT (port 0: pick one)");
  app.add_option("--metrics-listen", flags.metrics_listen,
                 "Prometheus /metrics address HOST:PORT (port 0: pick one)");
  app.add_option("--log-level", flags.log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  app.add_option("--predictor", flags.predictor_kind,
                 "hivt or constant_velocity, over predictor.kind (default: hivt, the bundled "
                 "trained weights)")
      ->check(CLI::IsMember({"hivt", "constant_velocity"}));
  app.add_flag("--print-config", flags.print_config, "Print the effective config and exit");
  app.footer(
      "Exit codes: 0 stopped after a full drain; 1 failed to start (config, model, warm-up, "
      "listen); 2 usage; 3 the drain was cut short: server.drain_timeout_s passed with work "
      "still running (every call was answered, UNAVAILABLE if unfinished), or a second "
      "SIGTERM/SIGINT came (exit at once).");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? kExitOk : kExitUsage;
  }
  return Run(flags);
}
