// hivt-server: flags -> config -> object graph -> serve -> graceful stop on SIGTERM/SIGINT.
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <absl/time/clock.h>
#include <fcntl.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include "model/runtime.h"
#include "server/server.h"
#include "server/server_config.h"

namespace {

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

// The write end of the stop-signal pipe; the handler only writes the signal number to it. A
// signal handler reaches only globals.
int stop_pipe[2] = {-1, -1};  // NOLINT(cppcoreguidelines-avoid-non-const-global-variables)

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

// Ends the process now: no destructor runs, so no thread still inside a batch or a map load is
// waited for. The log is flushed first.
[[noreturn]] void ExitNow(int code) {
  spdlog::default_logger()->flush();
  std::fflush(nullptr);
  _exit(code);
}

int Run(const Flags& flags) {
  absl::StatusOr<hivt::server::ServerConfig> loaded =
      flags.config_path.empty() ? hivt::server::ServerConfig()
                                : hivt::server::LoadServerConfig(flags.config_path);
  if (!loaded.ok()) {
    spdlog::error("config_failed status={}", loaded.status().ToString());
    return kExitFailure;
  }
  hivt::server::ServerConfig config = *std::move(loaded);
  for (const std::string& deprecation : config.deprecations) {
    spdlog::warn("config_deprecated {}", deprecation);
  }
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
    std::fputs(hivt::server::ToYaml(config).c_str(), stdout);
    return kExitOk;
  }

  // Libraries start threads before main (OpenBLAS's pool), so a stop signal may land on any
  // thread: a handler forwards it through a pipe to this one.
  if (absl::Status status = InstallStopSignalPipe(); !status.ok()) {
    spdlog::error("signal_setup_failed status={}", status.ToString());
    return kExitFailure;
  }
  // libtorch's threads and allocator policy, once, before a model loads (constant velocity
  // runs without libtorch and leaves them as they are).
  if (config.predictor.kind == "hivt") {
    hivt::model::ConfigureRuntime(
        config.runtime.IntraOpThreads(hivt::server::HardwareCores(), config.batching.workers));
  }

  absl::StatusOr<std::unique_ptr<hivt::server::HivtServer>> server =
      hivt::server::HivtServer::Create(config);
  if (!server.ok()) return kExitFailure;  // the failed step is logged
  if (!(*server)->Serve().ok()) return kExitFailure;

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
  if (absl::Status drained = (*server)->Drain(drain_deadline); !drained.ok()) {
    // The pools are still stopping: the process ends without waiting for them.
    spdlog::warn("shutdown_cut drain_timeout_s={} reason=\"{}\" exit_code={}",
                 absl::ToDoubleSeconds(config.drain_timeout), std::string(drained.message()),
                 kExitDrainCut);
    ExitNow(kExitDrainCut);
  }
  const unsigned char stop_watching = kStopWatching;
  (void)!write(stop_pipe[1], &stop_watching, 1);
  second_signal.join();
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
