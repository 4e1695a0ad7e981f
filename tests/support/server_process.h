// ServerProcess: the real hivt-server binary started on 127.0.0.1:0 for integration tests; the
// ports it bound are read from its startup log line.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <absl/status/statusor.h>
#include <sys/types.h>

namespace hivt::testing {

class ServerProcess {
 public:
  // Starts the server with --listen/--metrics-listen on free loopback ports (unless `extra_args`
  // name their own) plus `extra_args`, and returns once it has logged server_started (a 60 s
  // safety net fails the start).
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(
      const std::vector<std::string>& extra_args = {});
  ~ServerProcess();  // SIGKILL if still running

  const std::string& grpc_address() const { return grpc_address_; }
  const std::string& metrics_address() const { return metrics_address_; }
  pid_t pid() const { return pid_; }

  // Sends `signal` and waits for the exit; returns the exit code (or 128 + signal when killed).
  int SignalAndWait(int signal);

 private:
  ServerProcess() = default;
  pid_t pid_ = -1;
  int stderr_fd_ = -1;
  std::string grpc_address_;
  std::string metrics_address_;
  std::thread log_drain_;  // keeps reading stderr so the server never blocks on a full pipe
};

// GET http://<address><path>; the body, or an error for a transport failure or non-200.
absl::StatusOr<std::string> HttpGet(const std::string& address, const std::string& path);

// The value of one series (name and labels as printed) in Prometheus text, or -1 when absent.
double MetricValue(const std::string& metrics, const std::string& series);

// The server's /metrics page; "" (and a failed expectation) when it cannot be read.
std::string ScrapeMetrics(const ServerProcess& server);

// Polls the server's /metrics until `done` holds for the value of `series`, for at most a
// minute: a call is counted a moment after its client has the status.
void WaitForMetric(const ServerProcess& server, const std::string& series,
                   const std::function<bool(double)>& done);

}  // namespace hivt::testing
