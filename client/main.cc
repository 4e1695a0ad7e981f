// hivt-client: smoke tests and evaluation against a running hivt-server. Results go to stdout
// (a table, or JSON with --json); logs and errors to stderr.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <memory>
#include <optional>
#include <utility>

#include <CLI/CLI.hpp>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "bench.h"
#include "channel.h"
#include "common/atomic_file.h"
#include "eval_report.h"
#include "geo/city_frame.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "map/hd_map_loader.h"
#include "replay.h"
#include "scene/forecast_metrics.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "scene/scene_input.h"
#include "scene_request.h"
#include "svg_writer.h"

namespace {

namespace fs = std::filesystem;
namespace v1 = hivt::v1;

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

struct CommonOptions {
  std::string target = "127.0.0.1:50051";
  hivt::client::ChannelSecurity security;
  double timeout_s = 30.0;
  bool json = false;
};

struct PredictOptions {
  std::string scene_path;
  std::string map_path;
  std::string lanelet2_map_path;
  std::string lanelet2_name;
  std::string map_source = "auto";
  std::string svg_path;
  int horizon_steps = 60;
  int num_modes = 6;
  // "scene": the scene's own frame (its AV2 city's, or its region's by name); "wgs84": longitude
  // and latitude without a city or region, for the server to find the region.
  std::string frame = "scene";
};

struct EvalOptions {
  std::string scenes_dir;
  std::string map_source = "auto";
  std::string csv_path;  // per group, class, k and horizon
  std::string label;     // the CSV's label column; empty: the map source
};

struct ChartOptions {
  std::vector<std::string> csv_paths;
  std::string svg_path;
};

// A --map-source name (checked by CLI11) as the wire enum.
v1::MapSource MapSourceOfFlag(const std::string& name) {
  return hivt::client::MapSourceToProto(*hivt::scene::MapSourceFromName(name));
}

// Exits with a usage error when a TLS file cannot be read: nothing can be sent without it.
std::shared_ptr<grpc::Channel> MakeChannel(const CommonOptions& options) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      hivt::client::MakeChannel(options.target, options.security, args);
  if (!channel.ok()) {
    std::fprintf(stderr, "error: %s\n", channel.status().ToString().c_str());
    std::exit(kExitUsage);  // NOLINT(concurrency-mt-unsafe): before any thread of the client
  }
  return *std::move(channel);
}

void SetDeadline(grpc::ClientContext* context, const CommonOptions& options) {
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::microseconds(static_cast<int64_t>(options.timeout_s * 1e6)));
}

int FailRpc(const char* what, const grpc::Status& status) {
  static constexpr const char* kCodes[] = {"OK",
                                           "CANCELLED",
                                           "UNKNOWN",
                                           "INVALID_ARGUMENT",
                                           "DEADLINE_EXCEEDED",
                                           "NOT_FOUND",
                                           "ALREADY_EXISTS",
                                           "PERMISSION_DENIED",
                                           "RESOURCE_EXHAUSTED",
                                           "FAILED_PRECONDITION",
                                           "ABORTED",
                                           "OUT_OF_RANGE",
                                           "UNIMPLEMENTED",
                                           "INTERNAL",
                                           "UNAVAILABLE",
                                           "DATA_LOSS",
                                           "UNAUTHENTICATED"};
  const int code = static_cast<int>(status.error_code());
  std::fprintf(stderr, "error: %s failed: %s: %s\n", what,
               code >= 0 && code <= 16 ? kCodes[code] : "UNKNOWN", status.error_message().c_str());
  return kExitFailure;
}

std::string ToJson(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  return json;
}

int RunHealth(const CommonOptions& options) {
  auto stub = grpc::health::v1::Health::NewStub(MakeChannel(options));
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  grpc::ClientContext context;
  SetDeadline(&context, options);
  const grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) return FailRpc("health", status);
  const std::string state =
      grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
  if (options.json) {
    std::printf("{\"status\": \"%s\"}\n", state.c_str());
  } else {
    std::printf("%s\n", state.c_str());
  }
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING ? kExitOk
                                                                             : kExitFailure;
}

int RunInfo(const CommonOptions& options) {
  auto stub = v1::ModelService::NewStub(MakeChannel(options));
  v1::GetModelInfoRequest request;
  v1::GetModelInfoResponse response;
  grpc::ClientContext context;
  SetDeadline(&context, options);
  const grpc::Status status = stub->GetModelInfo(&context, request, &response);
  if (!status.ok()) return FailRpc("GetModelInfo", status);
  if (options.json) {
    std::printf("%s\n", ToJson(response).c_str());
    return kExitOk;
  }
  for (const v1::ModelInfo& model : response.models()) {
    std::printf("%s%s  version=%s kind=%s device=%s trained=%s\n", model.name().c_str(),
                model.is_default() ? " (default)" : "", model.version().c_str(),
                model.kind().c_str(), model.device().c_str(), model.trained() ? "yes" : "no");
    std::map<std::string, std::string> config(model.config().begin(), model.config().end());
    for (const auto& [key, value] : config) std::printf("  %s: %s\n", key.c_str(), value.c_str());
    if (!model.weights_path().empty()) {
      std::printf("  weights: %s (sha256 %s)\n", model.weights_path().c_str(),
                  model.weights_sha256().c_str());
    }
  }
  return kExitOk;
}

void PrintRegion(const v1::Region& region) {
  std::string state = v1::RegionState_Name(region.state());
  state = state.substr(std::string("REGION_STATE_").size());
  std::printf("%-16s %-8s v%-3lld %8lld lanes %10lld bytes  utm %d origin %.6f,%.6f  %s%s%s\n",
              region.name().c_str(), state.c_str(), static_cast<long long>(region.version()),
              static_cast<long long>(region.lane_segments()),
              static_cast<long long>(region.resident_bytes()), region.frame().utm_zone(),
              region.frame().origin().lat_deg(), region.frame().origin().lon_deg(),
              region.source_path().c_str(),
              region.reason().empty() ? "" : "  reason: ", region.reason().c_str());
}

// Lists the server's map regions, or loads one (`load`: a region name, or an AV2 city's code or
// name).
int RunRegions(const CommonOptions& options, const std::string& load) {
  auto stub = v1::MapService::NewStub(MakeChannel(options));
  grpc::ClientContext context;
  SetDeadline(&context, options);
  if (!load.empty()) {
    v1::LoadRegionRequest request;
    if (const std::optional<hivt::scene::City> city = hivt::scene::CityFromCodeOrName(load)) {
      request.set_city(hivt::client::CityToProto(*city));
    } else {
      request.set_name(load);
    }
    v1::Region region;
    const grpc::Status status = stub->LoadRegion(&context, request, &region);
    if (!status.ok()) return FailRpc("LoadRegion", status);
    if (options.json) {
      std::printf("%s\n", ToJson(region).c_str());
    } else {
      PrintRegion(region);
    }
    return region.state() == v1::REGION_STATE_READY ? kExitOk : kExitFailure;
  }
  v1::ListRegionsResponse response;
  const grpc::Status status = stub->ListRegions(&context, {}, &response);
  if (!status.ok()) return FailRpc("ListRegions", status);
  if (options.json) {
    std::printf("%s\n", ToJson(response).c_str());
    return kExitOk;
  }
  if (response.regions().empty()) std::printf("no map regions configured\n");
  for (const v1::Region& region : response.regions()) PrintRegion(region);
  return kExitOk;
}

void PrintForecastTable(const v1::SceneForecast& forecast, bool wgs84 = false) {
  std::printf("scene %s  map=%s %s%s%s\n", forecast.scene_id().c_str(),
              v1::MapSource_Name(forecast.map_source_used()).c_str(),
              forecast.map_version().c_str(), forecast.fallback() ? "  fallback: " : "",
              forecast.fallback_reason().c_str());
  std::printf("%-40s %4s %8s %12s %12s %12s %12s\n", "track", "rank", "prob", "x_1s", "y_1s",
              "x_end", "y_end");
  for (const v1::AgentForecast& agent : forecast.agents()) {
    for (int r = 0; r < agent.trajectories_size(); ++r) {
      const v1::Trajectory& trajectory = agent.trajectories(r);
      const int n = trajectory.points_size();
      const v1::TrajectoryPoint& one_s = trajectory.points(std::min(9, n - 1));
      const v1::TrajectoryPoint& end = trajectory.points(n - 1);
      std::printf(wgs84 ? "%-40s %4d %8.4f %12.7f %12.7f %12.7f %12.7f\n"
                        : "%-40s %4d %8.4f %12.3f %12.3f %12.3f %12.3f\n",
                  r == 0 ? agent.track_id().c_str() : "", r, trajectory.probability(), one_s.x(),
                  one_s.y(), end.x(), end.y());
    }
  }
  const v1::StageTimings& t = forecast.timings();
  std::printf("not forecast: %d agents; server time %.3f ms (queue %.3f, model %.3f)\n",
              forecast.not_forecast_track_ids_size(), t.total_seconds() * 1e3,
              t.queue_seconds() * 1e3, t.model_seconds() * 1e3);
}

// The frame a scenario's positions are in: its AV2 city's, or its region's as the server states it
// (ListRegions).
absl::StatusOr<hivt::geo::CityFrameParams> FrameOfScene(
    const CommonOptions& options, const std::shared_ptr<grpc::Channel>& channel,
    const hivt::scene::ScenarioFile& scenario) {
  if (scenario.scene.city) return hivt::geo::FindAv2CityFrame(scenario.scene.region);
  auto stub = v1::MapService::NewStub(channel);
  grpc::ClientContext context;
  SetDeadline(&context, options);
  v1::ListRegionsResponse response;
  const grpc::Status status = stub->ListRegions(&context, {}, &response);
  if (!status.ok()) {
    return absl::UnavailableError(absl::StrCat("ListRegions: ", status.error_message()));
  }
  for (const v1::Region& region : response.regions()) {
    if (region.name() == scenario.scene.region) return hivt::client::FrameOfRegion(region);
  }
  return absl::NotFoundError(absl::StrCat("the server has no region named ", scenario.scene.region,
                                          ", the scene's (ListRegions)"));
}

int RunPredict(const CommonOptions& options, const PredictOptions& predict) {
  absl::StatusOr<hivt::scene::ScenarioFile> scenario =
      hivt::scene::ReadScenarioCsv(predict.scene_path);
  if (!scenario.ok()) {
    std::fprintf(stderr, "error: %s\n", scenario.status().ToString().c_str());
    return kExitFailure;
  }
  hivt::client::SceneRequestOptions request_options;
  request_options.map_source = MapSourceOfFlag(predict.map_source);
  if (!predict.map_path.empty()) request_options.map_json = predict.map_path;
  if (!predict.lanelet2_map_path.empty()) request_options.lanelet2_map = predict.lanelet2_map_path;
  request_options.lanelet2_name = predict.lanelet2_name;
  request_options.horizon_steps = predict.horizon_steps;
  request_options.num_modes = predict.num_modes;
  absl::StatusOr<v1::Scene> scene = hivt::client::SceneFromScenario(*scenario, request_options);
  if (!scene.ok()) {
    std::fprintf(stderr, "error: %s\n", scene.status().ToString().c_str());
    return kExitFailure;
  }
  std::shared_ptr<grpc::Channel> channel = MakeChannel(options);
  const bool wgs84 = predict.frame == "wgs84";
  std::optional<hivt::geo::CityFrameParams> scene_frame;
  if (wgs84) {
    absl::StatusOr<hivt::geo::CityFrameParams> frame = FrameOfScene(options, channel, *scenario);
    if (!frame.ok()) {
      std::fprintf(stderr, "error: %s\n", frame.status().ToString().c_str());
      return kExitFailure;
    }
    scene_frame = *frame;
    if (absl::Status converted = hivt::client::SceneToWgs84(*scene_frame, &*scene);
        !converted.ok()) {
      std::fprintf(stderr, "error: %s\n", converted.ToString().c_str());
      return kExitFailure;
    }
  }
  v1::PredictRequest request;
  *request.add_scenes() = *std::move(scene);
  v1::PredictResponse response;
  grpc::ClientContext context;
  SetDeadline(&context, options);
  auto stub = v1::PredictionService::NewStub(channel);
  const grpc::Status status = stub->Predict(&context, request, &response);
  if (!status.ok()) return FailRpc("Predict", status);
  if (options.json) {
    std::printf("%s\n", ToJson(response).c_str());
  } else {
    std::printf("model %s %s", response.model_name().c_str(), response.model_version().c_str());
    const auto region = context.GetServerTrailingMetadata().find("x-hivt-region");
    if (region != context.GetServerTrailingMetadata().end()) {
      std::printf("  region %.*s", static_cast<int>(region->second.size()), region->second.data());
    }
    std::printf("%s\n", wgs84 ? "  (WGS84: x longitude, y latitude)" : "");
    for (const v1::SceneForecast& forecast : response.scenes()) {
      PrintForecastTable(forecast, wgs84);
    }
  }
  if (scene_frame) {
    // The picture is drawn in the scene's own frame, with its ground truth.
    if (absl::Status back =
            hivt::client::ForecastFromWgs84(*scene_frame, response.mutable_scenes(0));
        !back.ok()) {
      std::fprintf(stderr, "error: %s\n", back.ToString().c_str());
      return kExitFailure;
    }
  }
  if (!predict.svg_path.empty()) {
    std::vector<hivt::map::LanePolyline> lanes;
    if (!predict.map_path.empty()) {
      absl::StatusOr<hivt::map::HdMap> map = hivt::map::LoadHdMapFile(predict.map_path);
      if (!map.ok()) {
        std::fprintf(stderr, "error: %s\n", map.status().ToString().c_str());
        return kExitFailure;
      }
      lanes = map->centerlines;
    }
    absl::Status written =
        hivt::client::WriteForecastSvg(predict.svg_path, *scenario, lanes, response.scenes(0));
    if (!written.ok()) {
      std::fprintf(stderr, "error: %s\n", written.ToString().c_str());
      return kExitFailure;
    }
    std::fprintf(stderr, "wrote %s\n", predict.svg_path.c_str());
  }
  return kExitOk;
}

// Scores one response against the scenario's ground truth: every forecast agent whose 60 future
// steps are all observed.
void ScoreScene(const hivt::scene::ScenarioFile& scenario, const v1::SceneForecast& forecast,
                hivt::client::EvalReport* report) {
  std::map<std::string, size_t> agent_index;
  for (size_t i = 0; i < scenario.scene.agents.size(); ++i) {
    agent_index[scenario.scene.agents[i].track_id] = i;
  }
  for (const v1::AgentForecast& agent : forecast.agents()) {
    const size_t i = agent_index.at(agent.track_id());
    std::vector<std::array<double, 2>> truth;
    for (const hivt::scene::AgentState& state : scenario.futures[i]) {
      if (!state.valid) break;
      truth.push_back({state.x_m, state.y_m});
    }
    if (truth.size() != static_cast<size_t>(hivt::scene::kFutureSteps)) continue;
    hivt::scene::AgentForecast ranked;
    for (const v1::Trajectory& trajectory : agent.trajectories()) {
      hivt::scene::ForecastMode mode;
      mode.probability = trajectory.probability();
      for (const v1::TrajectoryPoint& point : trajectory.points()) {
        mode.points_m.push_back({point.x(), point.y()});
      }
      ranked.modes.push_back(std::move(mode));
    }
    report->Add(ranked, truth, scenario.scene.agents[i].object_type, scenario.object_categories[i]);
  }
}

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const size_t index =
      std::min(values.size() - 1,
               static_cast<size_t>(std::llround(q * static_cast<double>(values.size() - 1))));
  return values[index];
}

int RunEval(const CommonOptions& options, const EvalOptions& eval) {
  absl::StatusOr<std::vector<fs::path>> scene_dirs = hivt::scene::FindSceneDirs(eval.scenes_dir);
  if (!scene_dirs.ok()) {
    std::fprintf(stderr, "error: %s\n", scene_dirs.status().ToString().c_str());
    return kExitFailure;
  }
  if (scene_dirs->empty()) {
    std::fprintf(stderr, "error: no scenario.csv under %s\n", eval.scenes_dir.c_str());
    return kExitFailure;
  }
  auto stub = v1::PredictionService::NewStub(MakeChannel(options));
  hivt::client::EvalReport report;
  std::vector<double> latencies_ms;
  std::string model_name;
  std::map<std::string, int> map_used;
  for (const fs::path& dir : *scene_dirs) {
    absl::StatusOr<hivt::scene::SceneDir> scene_dir = hivt::scene::ReadSceneDir(dir);
    if (!scene_dir.ok()) {
      std::fprintf(stderr, "error: %s\n", scene_dir.status().ToString().c_str());
      return kExitFailure;
    }
    const hivt::scene::ScenarioFile& scenario = scene_dir->scenario;
    hivt::client::SceneRequestOptions request_options;
    request_options.map_source = MapSourceOfFlag(eval.map_source);
    if (request_options.map_source != v1::MAP_SOURCE_NONE) {
      request_options.map_json = scene_dir->hd_map_file;
    }
    absl::StatusOr<v1::Scene> scene = hivt::client::SceneFromScenario(scenario, request_options);
    if (!scene.ok()) {
      std::fprintf(stderr, "error: %s\n", scene.status().ToString().c_str());
      return kExitFailure;
    }
    v1::PredictRequest request;
    *request.add_scenes() = *std::move(scene);
    v1::PredictResponse response;
    grpc::ClientContext context;
    SetDeadline(&context, options);
    const auto start = std::chrono::steady_clock::now();
    const grpc::Status status = stub->Predict(&context, request, &response);
    latencies_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count());
    if (!status.ok()) return FailRpc("Predict", status);
    model_name = response.model_name();
    ++map_used[v1::MapSource_Name(response.scenes(0).map_source_used())];
    ScoreScene(scenario, response.scenes(0), &report);
  }
  if (!eval.csv_path.empty()) {
    const std::string label = eval.label.empty() ? eval.map_source : eval.label;
    if (absl::Status written = hivt::WriteFileAtomically(eval.csv_path, report.Csv(label));
        !written.ok()) {
      std::fprintf(stderr, "error: %s\n", written.ToString().c_str());
      return kExitFailure;
    }
  }
  // Table rows: group/class/k at the full horizon.
  const struct {
    const char* name = nullptr;
    hivt::client::EvalKey key;
  } kGroups[] = {{"focal/k1", {"focal", "all", 1, 60}},
                 {"focal/k6", {"focal", "all", 6, 60}},
                 {"scored/k1", {"scored", "all", 1, 60}},
                 {"scored/k6", {"scored", "all", 6, 60}},
                 {"all/k6", {"all", "all", 6, 60}},
                 {"vehicle/k6", {"all", "vehicle", 6, 60}},
                 {"pedestrian/k6", {"all", "pedestrian", 6, 60}},
                 {"cyclist/k6", {"all", "cyclist", 6, 60}}};
  if (options.json) {
    nlohmann::json out;
    out["model"] = model_name;
    out["map_source"] = eval.map_source;
    out["scenes"] = scene_dirs->size();
    out["map_source_used"] = map_used;
    for (const auto& group : kGroups) {
      const hivt::scene::MetricSummary s = report.Summary(group.key);
      out["metrics"][group.name] = {{"count", s.count},
                                    {"min_ade", s.min_ade_m},
                                    {"min_fde", s.min_fde_m},
                                    {"miss_rate", s.miss_rate},
                                    {"brier_min_fde", s.brier_min_fde_m}};
    }
    out["latency_ms"] = {{"p50", Percentile(latencies_ms, 0.5)},
                         {"p90", Percentile(latencies_ms, 0.9)},
                         {"p99", Percentile(latencies_ms, 0.99)},
                         {"max", Percentile(latencies_ms, 1.0)}};
    std::printf("%s\n", out.dump(2).c_str());
    return kExitOk;
  }
  std::printf("model %s  map source %s  scenes %zu\n", model_name.c_str(), eval.map_source.c_str(),
              scene_dirs->size());
  std::printf("%-14s %6s %9s %9s %7s %13s\n", "group", "count", "minADE", "minFDE", "MR@2m",
              "brier-minFDE");
  for (const auto& group : kGroups) {
    const hivt::scene::MetricSummary s = report.Summary(group.key);
    std::printf("%-14s %6d %9.3f %9.3f %7.3f %13.3f\n", group.name, s.count, s.min_ade_m,
                s.min_fde_m, s.miss_rate, s.brier_min_fde_m);
  }
  std::printf("latency ms  p50 %.2f  p90 %.2f  p99 %.2f  max %.2f\n", Percentile(latencies_ms, 0.5),
              Percentile(latencies_ms, 0.9), Percentile(latencies_ms, 0.99),
              Percentile(latencies_ms, 1.0));
  return kExitOk;
}

int RunChart(const ChartOptions& chart) {
  std::vector<hivt::client::EvalRow> rows;
  for (const std::string& path : chart.csv_paths) {
    std::ifstream in(path);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    absl::StatusOr<std::vector<hivt::client::EvalRow>> parsed =
        hivt::client::ParseEvalCsv(text, path);
    if (!parsed.ok()) {
      std::fprintf(stderr, "error: %s\n", parsed.status().ToString().c_str());
      return kExitFailure;
    }
    rows.insert(rows.end(), parsed->begin(), parsed->end());
  }
  if (absl::Status written =
          hivt::WriteFileAtomically(chart.svg_path, hivt::client::EvalChartSvg(rows));
      !written.ok()) {
    std::fprintf(stderr, "error: %s\n", written.ToString().c_str());
    return kExitFailure;
  }
  std::fprintf(stderr, "wrote %s\n", chart.svg_path.c_str());
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CommonOptions common;
  PredictOptions predict;
  EvalOptions eval;
  CLI::App app{"hivt-client: talk to a hivt-server"};
  app.set_version_flag("--version", std::string(HIVT_VERSION));
  app.require_subcommand(1);
  auto add_common = [&](CLI::App* command) {
    command->add_option("--target", common.target, "server address HOST:PORT")
        ->capture_default_str();
    hivt::client::AddChannelSecurityOptions(command, common.security);
    command->add_option("--timeout", common.timeout_s, "RPC deadline in seconds")
        ->capture_default_str()
        ->check(CLI::PositiveNumber);
    command->add_flag("--json", common.json, "print JSON instead of a table");
  };
  CLI::App* health = app.add_subcommand("health", "gRPC health check (exit 0 when SERVING)");
  add_common(health);
  CLI::App* info = app.add_subcommand("info", "the served models and their provenance");
  add_common(info);
  CLI::App* regions = app.add_subcommand("regions", "the server's OSM regions and their state");
  add_common(regions);
  std::string load_region;
  regions->add_option("--load", load_region,
                      "load (or reload) this region now: PIT, liechtenstein, ...");
  CLI::App* predict_cmd = app.add_subcommand("predict", "forecast one AV2 scenario.csv");
  add_common(predict_cmd);
  predict_cmd->add_option("--scene", predict.scene_path, "AV2 scenario.csv")
      ->required()
      ->check(CLI::ExistingFile);
  predict_cmd->add_option("--map", predict.map_path, "AV2 map JSON to send inline")
      ->check(CLI::ExistingFile);
  predict_cmd->add_option("--map-source", predict.map_source, "hd, lanelet2, osm, none or auto")
      ->capture_default_str()
      ->check(CLI::IsMember({"hd", "lanelet2", "osm", "none", "auto"}));
  CLI::Option* lanelet2_map = predict_cmd
                                  ->add_option("--lanelet2-map", predict.lanelet2_map_path,
                                               "Lanelet2 .osm file to send inline")
                                  ->check(CLI::ExistingFile);
  predict_cmd
      ->add_option("--lanelet2-name", predict.lanelet2_name,
                   "a Lanelet2 map the server preloads (maps.lanelet2.maps)")
      ->excludes(lanelet2_map);
  predict_cmd->add_option("--svg", predict.svg_path, "write a picture of the forecast");
  predict_cmd
      ->add_option("--frame", predict.frame,
                   "scene: the scene's AV2 city or region frame; wgs84: send longitude and "
                   "latitude (the server finds the region) and print the answer in WGS84")
      ->capture_default_str()
      ->check(CLI::IsMember({"scene", "wgs84"}));
  predict_cmd->add_option("--horizon", predict.horizon_steps, "forecast steps (1-60)")
      ->capture_default_str();
  predict_cmd->add_option("--modes", predict.num_modes, "trajectories per agent (1-6)")
      ->capture_default_str();
  CLI::App* eval_cmd =
      app.add_subcommand("eval", "forecast every scene under a directory and score it");
  add_common(eval_cmd);
  eval_cmd->add_option("--scenes", eval.scenes_dir, "directory of scene folders")
      ->required()
      ->check(CLI::ExistingDirectory);
  eval_cmd->add_option("--map-source", eval.map_source, "hd, osm, none or auto")
      ->capture_default_str()
      ->check(CLI::IsMember({"hd", "osm", "none", "auto"}));
  eval_cmd->add_option("--csv", eval.csv_path,
                       "write metrics per group, class, k and horizon (1-6 s) as CSV");
  eval_cmd->add_option("--label", eval.label, "the CSV's label column (default: the map source)")
      ->check(
          [](const std::string& label) {
            // The CSV stays plain comma-separated: a label never needs quoting.
            return label.find_first_of(",\"\r\n") == std::string::npos
                       ? std::string()
                       : std::string("a label may not contain commas, quotes or line breaks");
          },
          "LABEL");
  ChartOptions chart;
  CLI::App* chart_cmd = app.add_subcommand(
      "chart", "draw eval CSVs of several runs (HD, OSM, no map, constant velocity) as one SVG");
  chart_cmd->add_option("--csv", chart.csv_paths, "eval --csv files")
      ->required()
      ->check(CLI::ExistingFile);
  chart_cmd->add_option("--svg", chart.svg_path, "the chart to write")->required();
  hivt::client::BenchOptions bench;
  CLI::App* bench_cmd = hivt::client::AddBenchCommand(app, bench);
  hivt::client::ReplayOptions replay;
  CLI::App* replay_cmd = app.add_subcommand(
      "replay", "replay AV2 scenes as planner sessions (StreamForecasts), or --unary as Predict");
  add_common(replay_cmd);
  hivt::client::AddReplayOptions(replay_cmd, replay);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? kExitOk : kExitUsage;
  }
  if (health->parsed()) return RunHealth(common);
  if (info->parsed()) return RunInfo(common);
  if (regions->parsed()) return RunRegions(common, load_region);
  if (predict_cmd->parsed()) return RunPredict(common, predict);
  if (bench_cmd->parsed()) return hivt::client::RunBench(bench);
  if (chart_cmd->parsed()) return RunChart(chart);
  if (replay_cmd->parsed()) {
    replay.target = common.target;
    replay.security = common.security;
    replay.timeout_s = common.timeout_s;
    replay.json = common.json;
    return hivt::client::RunReplay(replay);
  }
  return RunEval(common, eval);
}
