#include "bench.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <curl/curl.h>
#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "common/status_macros.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "measurement.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "scene/scene_input.h"
#include "scene_request.h"

namespace hivt::client {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;

constexpr const char* kCodeNames[] = {
    "OK",        "CANCELLED",      "UNKNOWN",           "INVALID_ARGUMENT",   "DEADLINE_EXCEEDED",
    "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
    "ABORTED",   "OUT_OF_RANGE",   "UNIMPLEMENTED",     "INTERNAL",           "UNAVAILABLE",
    "DATA_LOSS", "UNAUTHENTICATED"};

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// When the answers with one non-OK code came, in seconds since the run started: a failover
// shows as a short span of UNAVAILABLE, an overload as a long one.
struct ErrorSpan {
  double first_s = 0.0;
  double last_s = 0.0;
};

// What the run measured; thread-safe.
class Recorder {
 public:
  Recorder(Clock::time_point start, Clock::time_point measure_from, int64_t expected)
      : start_(start), measure_from_(measure_from) {
    latencies_ms_.reserve(static_cast<size_t>(expected));
  }
  void Record(Clock::time_point sent, Clock::time_point answered, const grpc::Status& status,
              const v1::PredictResponse& response) {
    std::lock_guard<std::mutex> lock(mu_);
    ++answered_total_;
    if (answered < measure_from_) return;
    last_ = std::max(last_, answered);
    const int code = static_cast<int>(status.error_code());
    const char* code_name = code >= 0 && code <= 16 ? kCodeNames[code] : "UNKNOWN";
    ++by_code_[code_name];
    if (!status.ok()) {
      const double at_s = Seconds(answered - start_);
      auto [span, fresh] = error_spans_.try_emplace(code_name, ErrorSpan{at_s, at_s});
      if (!fresh) {
        span->second.first_s = std::min(span->second.first_s, at_s);
        span->second.last_s = std::max(span->second.last_s, at_s);
      }
      return;
    }
    latencies_ms_.push_back(std::chrono::duration<double, std::milli>(answered - sent).count());
    ok_scenes_ += response.scenes_size();
    if (response.scenes_size() > 0) {
      // Every scene of a request shares the request's total; model time is per scene's batch.
      server_total_s_ += response.scenes(0).timings().total_seconds();
      server_model_s_ += response.scenes(0).timings().model_seconds();
      server_queue_s_ += response.scenes(0).timings().queue_seconds();
    }
  }
  int64_t answered() {
    std::lock_guard<std::mutex> lock(mu_);
    return answered_total_;
  }
  int64_t ok_scenes() {
    std::lock_guard<std::mutex> lock(mu_);
    return ok_scenes_;
  }

  struct Summary {
    int64_t counted = 0;
    int64_t ok = 0;
    int64_t ok_scenes = 0;
    double window_s = 0.0;
    double last_answer_s = 0.0;  // since the start; 0 without a counted answer
    std::map<std::string, int64_t> by_code;
    std::map<std::string, ErrorSpan> error_spans;
    LatencyStats latency_ms;
    double server_total_ms = 0, server_model_ms = 0, server_queue_ms = 0;
  };
  // `scheduled_end`: when the run's schedule ended (the duration, or the request cap).
  Summary Summarize(Clock::time_point scheduled_end) {
    std::lock_guard<std::mutex> lock(mu_);
    Summary s;
    for (const auto& [code, count] : by_code_) s.counted += count;
    s.by_code = by_code_;
    s.error_spans = error_spans_;
    s.ok = static_cast<int64_t>(latencies_ms_.size());
    s.ok_scenes = ok_scenes_;
    s.window_s = MeasuringWindowSeconds(measure_from_, scheduled_end, last_);
    if (last_ != Clock::time_point::min()) s.last_answer_s = Seconds(last_ - start_);
    s.latency_ms = SummarizeLatencies(latencies_ms_);
    if (s.ok > 0) {
      s.server_total_ms = server_total_s_ * 1e3 / s.ok;
      s.server_model_ms = server_model_s_ * 1e3 / s.ok;
      s.server_queue_ms = server_queue_s_ * 1e3 / s.ok;
    }
    return s;
  }

 private:
  const Clock::time_point start_;
  const Clock::time_point measure_from_;
  std::mutex mu_;
  std::vector<double> latencies_ms_;
  std::map<std::string, int64_t> by_code_;
  std::map<std::string, ErrorSpan> error_spans_;
  int64_t answered_total_ = 0;
  int64_t ok_scenes_ = 0;
  double server_total_s_ = 0.0;
  double server_model_s_ = 0.0;
  double server_queue_s_ = 0.0;
  Clock::time_point last_ = Clock::time_point::min();
};

size_t AppendBody(char* data, size_t size, size_t count, void* out) {
  static_cast<std::string*>(out)->append(data, size * count);
  return size * count;
}

// GET http://<address>/metrics, or empty on failure.
std::string FetchMetrics(const std::string& address) {
  if (address.empty()) return "";
  CURL* curl = curl_easy_init();
  if (curl == nullptr) return "";
  std::string body;
  const std::string url = "http://" + address + "/metrics";
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, &AppendBody);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &body);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, 5000L);
  const CURLcode result = curl_easy_perform(curl);
  curl_easy_cleanup(curl);
  return result == CURLE_OK ? body : "";
}

// The sum of every series of `name` (all label sets) in Prometheus text.
double SumSeries(const std::string& metrics, const std::string& name) {
  double total = 0.0;
  std::istringstream lines(metrics);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.compare(0, name.size(), name) != 0 || line.size() <= name.size()) continue;
    const char next = line[name.size()];
    if (next != '{' && next != ' ') continue;
    const size_t space = line.rfind(' ');
    try {
      total += std::stod(line.substr(space + 1));
    } catch (const std::exception&) {  // a malformed line: skip it
    }
  }
  return total;
}

struct BatchStats {
  double batches = 0, scenes = 0, agents = 0, model_s = 0, waits = 0, wait_s = 0;
  double rejected = 0;
};

BatchStats ReadBatchStats(const std::string& address) {
  const std::string metrics = FetchMetrics(address);
  BatchStats stats;
  stats.batches = SumSeries(metrics, "hivt_batch_scenes_count");
  stats.scenes = SumSeries(metrics, "hivt_batch_scenes_sum");
  stats.agents = SumSeries(metrics, "hivt_batch_agents_sum");
  stats.model_s = SumSeries(metrics, "hivt_batch_duration_seconds_sum");
  stats.waits = SumSeries(metrics, "hivt_queue_wait_seconds_count");
  stats.wait_s = SumSeries(metrics, "hivt_queue_wait_seconds_sum");
  stats.rejected = SumSeries(metrics, "hivt_batcher_rejections_total");
  return stats;
}

// One request per scene found, each with scenes_per_request scenes (cycling through them).
absl::StatusOr<std::vector<v1::PredictRequest>> LoadRequests(const BenchOptions& options) {
  HIVT_ASSIGN_OR_RETURN(const std::vector<fs::path> dirs, scene::FindSceneDirs(options.scenes_dir));
  if (dirs.empty()) {
    return absl::NotFoundError(options.scenes_dir + ": no scenario.csv below");
  }
  std::vector<v1::Scene> scenes;
  for (const fs::path& dir : dirs) {
    HIVT_ASSIGN_OR_RETURN(const scene::SceneDir scene_dir, scene::ReadSceneDir(dir));
    SceneRequestOptions request_options;
    request_options.map_source =
        MapSourceToProto(*scene::MapSourceFromName(options.map_source));  // checked by CLI11
    if (request_options.map_source == v1::MAP_SOURCE_HD) {
      request_options.map_json = scene_dir.hd_map_file;
    }
    HIVT_ASSIGN_OR_RETURN(v1::Scene request_scene,
                          SceneFromScenario(scene_dir.scenario, request_options));
    request_scene.set_predict_agents(AgentSelectionFromName(options.predict));
    scenes.push_back(std::move(request_scene));
  }
  std::vector<v1::PredictRequest> requests(scenes.size());
  for (size_t r = 0; r < requests.size(); ++r) {
    for (int k = 0; k < options.scenes_per_request; ++k) {
      *requests[r].add_scenes() = scenes[(r + k) % scenes.size()];
    }
  }
  return requests;
}

absl::StatusOr<std::vector<std::shared_ptr<grpc::Channel>>> MakeChannels(
    const BenchOptions& options, int count) {
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  channels.reserve(count);
  for (int i = 0; i < count; ++i) {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(256 << 20);
    args.SetMaxSendMessageSize(256 << 20);
    args.SetInt("hivt.bench_channel", i);  // distinct args: a connection of its own
    absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
        MakeChannel(options.target, options.security, args);
    if (!channel.ok()) return channel.status();
    channels.push_back(*std::move(channel));
  }
  return channels;
}

// Draws a progress bar on stderr until `stop`.
void ShowProgress(const BenchOptions& options, Recorder& recorder, Clock::time_point start,
                  const std::atomic<bool>& stop) {
  while (!stop.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    const double elapsed = Seconds(Clock::now() - start);
    const int64_t answered = recorder.answered();
    const double fraction =
        std::min(1.0, std::max(elapsed / options.duration_s,
                               static_cast<double>(answered) / options.max_requests));
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction * kWidth);
    std::fprintf(stderr, "\r[%-*s] %3.0f%%  %lld answered  %.0f scenes/s ", kWidth,
                 std::string(filled, '#').c_str(), fraction * 100.0,
                 static_cast<long long>(answered),
                 elapsed > 0 ? recorder.ok_scenes() / elapsed : 0.0);
  }
  std::fprintf(stderr, "\r%*s\r", 90, "");
}

using Channels = std::vector<std::shared_ptr<grpc::Channel>>;

// Returns when the schedule ended: `end`, or earlier when the request cap stopped the callers.
Clock::time_point RunClosedLoop(const BenchOptions& options,
                                const std::vector<v1::PredictRequest>& requests,
                                const Channels& channels, Recorder& recorder,
                                Clock::time_point end) {
  std::atomic<int64_t> issued{0};
  std::vector<std::thread> callers;
  callers.reserve(static_cast<size_t>(options.concurrency));
  for (int c = 0; c < options.concurrency; ++c) {
    callers.emplace_back([&, c] {
      auto stub = v1::PredictionService::NewStub(channels[c % channels.size()]);
      for (;;) {
        const int64_t n = issued++;
        if (n >= options.max_requests || Clock::now() >= end) return;
        const v1::PredictRequest& request = requests[n % requests.size()];
        grpc::ClientContext context;
        context.set_deadline(
            std::chrono::system_clock::now() +
            std::chrono::microseconds(static_cast<int64_t>(options.timeout_s * 1e6)));
        v1::PredictResponse response;
        const Clock::time_point sent = Clock::now();
        const grpc::Status status = stub->Predict(&context, request, &response);
        recorder.Record(sent, Clock::now(), status, response);
      }
    });
  }
  for (std::thread& caller : callers) caller.join();
  return std::min(Clock::now(), end);
}

// Returns when the schedule ended: `end`, or the planned send time of the first request the cap
// left out. Answers that come later extend the window, not the schedule.
Clock::time_point RunOpenLoop(const BenchOptions& options,
                              const std::vector<v1::PredictRequest>& requests,
                              const Channels& channels, Recorder& recorder, Clock::time_point start,
                              Clock::time_point end) {
  std::vector<std::unique_ptr<v1::PredictionService::Stub>> stubs;
  for (const auto& channel : channels) stubs.push_back(v1::PredictionService::NewStub(channel));
  struct Call {
    grpc::ClientContext context;
    v1::PredictResponse response;
    Clock::time_point scheduled;
  };
  std::mutex mu;
  std::condition_variable changed;
  int in_flight = 0;
  std::mt19937_64 random(42);
  std::exponential_distribution<double> gap(options.rate_rps);
  Clock::time_point next = start;
  for (int64_t n = 0; n < options.max_requests; ++n) {
    if (next >= end) break;
    std::this_thread::sleep_until(next);
    {
      std::unique_lock<std::mutex> lock(mu);
      changed.wait(lock, [&] { return in_flight < options.max_in_flight; });
      ++in_flight;
    }
    auto* call = new Call;
    call->scheduled = next;  // latency from the planned send: no coordinated omission
    call->context.set_deadline(
        std::chrono::system_clock::now() +
        std::chrono::microseconds(static_cast<int64_t>(options.timeout_s * 1e6)));
    stubs[n % stubs.size()]->async()->Predict(
        &call->context, &requests[n % requests.size()], &call->response,
        [&, call](const grpc::Status& status) {
          recorder.Record(call->scheduled, Clock::now(), status, call->response);
          delete call;
          std::lock_guard<std::mutex> lock(mu);
          --in_flight;
          changed.notify_all();
        });
    const double gap_s = options.arrival == "fixed" ? 1.0 / options.rate_rps : gap(random);
    next += std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(gap_s));
  }
  std::unique_lock<std::mutex> lock(mu);
  changed.wait(lock, [&] { return in_flight == 0; });
  return std::min(next, end);
}

void AppendCsv(const BenchOptions& options, const Recorder::Summary& s, const BatchStats& batch,
               double throughput_rps, double throughput_sps) {
  const bool fresh = !fs::exists(options.csv_path) || fs::file_size(options.csv_path) == 0;
  FILE* out = std::fopen(options.csv_path.c_str(), "a");
  if (out == nullptr) {
    std::fprintf(stderr, "error: %s: cannot open for appending\n", options.csv_path.c_str());
    return;
  }
  if (fresh) {
    std::fprintf(out,
                 "label,mode,concurrency,offered_rps,scenes_per_request,requests,ok,errors,"
                 "window_s,throughput_rps,throughput_scenes_per_s,p50_ms,p90_ms,p99_ms,p999_ms,"
                 "max_ms,server_total_ms,server_model_ms,server_queue_ms,batches,"
                 "mean_batch_scenes,mean_batch_agents,mean_batch_ms,mean_queue_wait_ms\n");
  }
  const double batches = std::max(1.0, batch.batches);
  std::fprintf(out,
               "%s,%s,%d,%.1f,%d,%lld,%lld,%lld,%.3f,%.1f,%.1f,%.3f,%.3f,%.3f,%.3f,%.3f,%.4f,%.4f,"
               "%.4f,%.0f,%.2f,%.1f,%.4f,%.4f\n",
               options.label.c_str(), options.mode.c_str(),
               options.mode == "closed" ? options.concurrency : 0,
               options.mode == "open" ? options.rate_rps : 0.0, options.scenes_per_request,
               static_cast<long long>(s.counted), static_cast<long long>(s.ok),
               static_cast<long long>(s.counted - s.ok), s.window_s, throughput_rps, throughput_sps,
               s.latency_ms.p50, s.latency_ms.p90, s.latency_ms.p99, s.latency_ms.p999,
               s.latency_ms.max, s.server_total_ms, s.server_model_ms, s.server_queue_ms,
               batch.batches, batch.scenes / batches, batch.agents / batches,
               batch.model_s * 1e3 / batches,
               batch.waits > 0 ? batch.wait_s * 1e3 / batch.waits : 0.0);
  std::fclose(out);
}

}  // namespace

CLI::App* AddBenchCommand(CLI::App& app, BenchOptions& options) {
  CLI::App* bench = app.add_subcommand(
      "bench", "load generator over real scenes: throughput, latency percentiles, batch stats");
  bench->add_option("--target", options.target, "server address HOST:PORT")->capture_default_str();
  AddChannelSecurityOptions(bench, options.security);
  bench->add_option("--metrics", options.metrics_target,
                    "the server's /metrics HOST:PORT, for batch statistics");
  bench->add_option("--scenes", options.scenes_dir, "directory of AV2 scene folders")
      ->capture_default_str()
      ->check(CLI::ExistingDirectory);
  bench->add_option("--map-source", options.map_source, "none, hd (inline maps), osm or auto")
      ->capture_default_str()
      ->check(CLI::IsMember({"none", "hd", "osm", "auto"}));
  bench->add_option("--predict", options.predict, "agents to forecast: all, scored or focal")
      ->capture_default_str()
      ->check(CLI::IsMember({"all", "scored", "focal"}));
  bench->add_option("--mode", options.mode, "closed (N callers) or open (arrival rate)")
      ->capture_default_str()
      ->check(CLI::IsMember({"closed", "open"}));
  bench->add_option("--concurrency,-c", options.concurrency, "closed loop: concurrent callers")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  bench->add_option("--rate", options.rate_rps, "open loop: requests per second")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  bench->add_option("--arrival", options.arrival, "open loop: poisson or fixed")
      ->capture_default_str()
      ->check(CLI::IsMember({"poisson", "fixed"}));
  bench->add_option("--scenes-per-request", options.scenes_per_request, "scenes in each request")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  bench->add_option("--requests,-n", options.max_requests, "stop after this many requests")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  bench->add_option("--duration", options.duration_s, "stop after this many seconds")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  bench->add_option("--warmup", options.warmup_s, "seconds not counted at the start")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  bench->add_option("--timeout", options.timeout_s, "per-request deadline in seconds")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  bench->add_option("--max-in-flight", options.max_in_flight, "open loop: outstanding requests cap")
      ->capture_default_str()
      ->check(CLI::Range(1, 1 << 20));
  bench->add_option("--csv", options.csv_path, "append one result row to this CSV file");
  bench->add_option("--label", options.label, "the row's label column in --csv");
  bench->add_flag("--json", options.json, "print JSON instead of a table");
  bench->add_flag("!--no-progress", options.progress, "no progress bar on stderr");
  return bench;
}

int RunBench(const BenchOptions& options) {
  absl::StatusOr<std::vector<v1::PredictRequest>> requests = LoadRequests(options);
  if (!requests.ok()) {
    std::fprintf(stderr, "error: %s\n", requests.status().ToString().c_str());
    return kExitFailure;
  }
  // Closed loop: up to 4 connections shared by the callers; open loop: 4.
  absl::StatusOr<Channels> channels =
      MakeChannels(options, options.mode == "closed" ? std::min(options.concurrency, 4) : 4);
  if (!channels.ok()) {
    std::fprintf(stderr, "error: %s\n", channels.status().ToString().c_str());
    return kExitFailure;
  }
  const BatchStats before = ReadBatchStats(options.metrics_target);
  const Clock::time_point start = Clock::now();
  const double start_unix_s =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const Clock::time_point measure_from =
      start +
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options.warmup_s));
  const Clock::time_point end =
      start + std::chrono::duration_cast<Clock::duration>(
                  std::chrono::duration<double>(options.warmup_s + options.duration_s));
  Recorder recorder(start, measure_from, options.max_requests);
  std::atomic<bool> stop{false};
  std::thread progress;
  if (options.progress && isatty(STDERR_FILENO)) {
    progress = std::thread([&] { ShowProgress(options, recorder, start, stop); });
  }
  const Clock::time_point scheduled_end =
      options.mode == "closed" ? RunClosedLoop(options, *requests, *channels, recorder, end)
                               : RunOpenLoop(options, *requests, *channels, recorder, start, end);
  stop = true;
  if (progress.joinable()) progress.join();
  const BatchStats after = ReadBatchStats(options.metrics_target);
  BatchStats batch;
  batch.batches = after.batches - before.batches;
  batch.scenes = after.scenes - before.scenes;
  batch.agents = after.agents - before.agents;
  batch.model_s = after.model_s - before.model_s;
  batch.waits = after.waits - before.waits;
  batch.wait_s = after.wait_s - before.wait_s;
  batch.rejected = after.rejected - before.rejected;

  const Recorder::Summary s = recorder.Summarize(scheduled_end);
  const double scheduled_end_s = Seconds(scheduled_end - start);
  const bool stopped_by_cap = scheduled_end < end;
  const double window = std::max(1e-9, s.window_s);
  const double throughput_rps = s.ok / window;
  const double throughput_sps = s.ok_scenes / window;
  const double batches = std::max(1.0, batch.batches);
  if (!options.csv_path.empty()) AppendCsv(options, s, batch, throughput_rps, throughput_sps);
  if (options.json) {
    nlohmann::json out;
    out["mode"] = options.mode;
    out["concurrency"] = options.concurrency;
    out["rate_rps"] = options.rate_rps;
    out["scenes_per_request"] = options.scenes_per_request;
    out["requests"] = s.counted;
    out["ok"] = s.ok;
    out["by_code"] = s.by_code;
    // Error times are relative to start_unix_s, so a caller can line them up with what it did
    // to the servers meanwhile (a replica killed, a rollout).
    out["start_unix_s"] = start_unix_s;
    out["errors"] = nlohmann::json::object();
    for (const auto& [code, span] : s.error_spans) {
      out["errors"][code] = {
          {"count", s.by_code.at(code)}, {"first_s", span.first_s}, {"last_s", span.last_s}};
    }
    // The window runs from the end of warm-up to the later of the schedule's end and the last
    // answer; the schedule ends at the duration, or earlier at the request cap.
    out["window_s"] = s.window_s;
    out["window"] = {{"from_s", options.warmup_s},
                     {"scheduled_end_s", scheduled_end_s},
                     {"last_answer_s", s.last_answer_s},
                     {"stopped_by", stopped_by_cap ? "request_cap" : "duration"}};
    out["throughput_rps"] = throughput_rps;
    out["throughput_scenes_per_s"] = throughput_sps;
    out["latency_ms"] = {{"p50", s.latency_ms.p50}, {"p90", s.latency_ms.p90},
                         {"p99", s.latency_ms.p99}, {"p99.9", s.latency_ms.p999},
                         {"max", s.latency_ms.max}, {"mean", s.latency_ms.mean}};
    out["server_ms"] = {
        {"total", s.server_total_ms}, {"model", s.server_model_ms}, {"queue", s.server_queue_ms}};
    if (!options.metrics_target.empty()) {
      out["batches"] = {
          {"count", batch.batches},
          {"mean_scenes", batch.scenes / batches},
          {"mean_agents", batch.agents / batches},
          {"mean_model_ms", batch.model_s * 1e3 / batches},
          {"mean_queue_wait_ms", batch.waits > 0 ? batch.wait_s * 1e3 / batch.waits : 0.0},
          {"rejections", batch.rejected}};
    }
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    if (options.mode == "closed") {
      std::printf("closed loop, %d callers, %d scenes/request, %.1f s measured\n",
                  options.concurrency, options.scenes_per_request, s.window_s);
    } else {
      std::printf("open loop, %s %.1f requests/s offered, %d scenes/request, %.1f s measured\n",
                  options.arrival.c_str(), options.rate_rps, options.scenes_per_request,
                  s.window_s);
    }
    std::printf("requests %lld  ok %lld", static_cast<long long>(s.counted),
                static_cast<long long>(s.ok));
    for (const auto& [code, count] : s.by_code) {
      if (code != "OK") std::printf("  %s %lld", code.c_str(), static_cast<long long>(count));
    }
    for (const auto& [code, span] : s.error_spans) {
      std::printf("\nerrors      %s from %.3f s to %.3f s after the start", code.c_str(),
                  span.first_s, span.last_s);
    }
    std::printf(
        "\nwindow      %.3f s: from the end of warm-up (%.1f s) to the later of the "
        "schedule's end (%.3f s%s) and the last answer (%.3f s)\n",
        s.window_s, options.warmup_s, scheduled_end_s,
        stopped_by_cap ? ", cut short by --requests" : "", s.last_answer_s);
    std::printf("throughput  %.1f requests/s  %.1f scenes/s\n", throughput_rps, throughput_sps);
    std::printf("latency ms  p50 %.3f  p90 %.3f  p99 %.3f  p99.9 %.3f  max %.3f\n",
                s.latency_ms.p50, s.latency_ms.p90, s.latency_ms.p99, s.latency_ms.p999,
                s.latency_ms.max);
    std::printf("server ms   total %.3f  model %.3f  queue %.3f  (mean per request)\n",
                s.server_total_ms, s.server_model_ms, s.server_queue_ms);
    if (!options.metrics_target.empty()) {
      std::printf(
          "batches     %.0f  mean scenes %.2f  mean agents %.1f  mean model ms %.3f  "
          "mean queue wait ms %.3f  rejections %.0f\n",
          batch.batches, batch.scenes / batches, batch.agents / batches,
          batch.model_s * 1e3 / batches, batch.waits > 0 ? batch.wait_s * 1e3 / batch.waits : 0.0,
          batch.rejected);
    }
  }
  return s.ok > 0 ? kExitOk : kExitFailure;
}

}  // namespace hivt::client
