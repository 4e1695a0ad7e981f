// hivt-client bench: load generator over real AV2 scenes. Closed loop (N callers, each waits
// for its answer) or open loop (a fixed or Poisson arrival rate, latency measured from the
// scheduled send time); bounded in requests and time. Reports throughput, latency percentiles,
// errors by status code with when the first and last of each came, and the server's batch
// statistics read from /metrics.
#pragma once

#include <cstdint>
#include <string>

#include "channel.h"

namespace hivt::client {

struct BenchOptions {
  std::string target = "127.0.0.1:50051";
  ChannelSecurity security;
  std::string metrics_target;  // HOST:PORT of the server's /metrics; empty: no batch statistics
  std::string scenes_dir = "data/scenes";
  std::string map_source = "none";  // hd inlines each scene's map archive in every request
  std::string predict = "all";      // all, scored or focal: how many agents get forecasts
  std::string mode = "closed";      // closed or open
  int concurrency = 8;              // closed loop: callers
  double rate_rps = 100.0;          // open loop: requests per second
  std::string arrival = "poisson";  // open loop: poisson or fixed
  int scenes_per_request = 1;
  int64_t max_requests = 20000;  // stop after this many requests ...
  double duration_s = 10.0;      // ... or this long, whichever comes first
  double warmup_s = 1.0;         // answers in the first seconds are not counted
  double timeout_s = 1.0;        // per-request deadline
  int max_in_flight = 4096;      // open loop: beyond this the generator waits (memory bound)
  std::string csv_path;          // append one result row (header when the file is new)
  std::string label;             // first CSV column, e.g. "batch16"
  bool json = false;
  bool progress = true;  // a progress bar on stderr
};

// Registers the `bench` subcommand on `app`, parsing into `options`.
CLI::App* AddBenchCommand(CLI::App& app, BenchOptions& options);

// Runs the benchmark; returns the process exit code.
int RunBench(const BenchOptions& options);

}  // namespace hivt::client
