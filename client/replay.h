// hivt-client replay: AV2 scenes replayed as a planner would run a session
// (PredictionService.StreamForecasts, docs/api.md section 5). Each session opens with the scene's
// first 50 steps as replay frames and its HD map inline once, then sends the remaining 60 steps as
// live frames at a fixed rate on a steady clock, open loop: a frame goes out on schedule whether
// or not the previous one was answered. With --unary the same frames go out as Predict calls (the
// 50-step histories ending at each frame), so both paths are measured on identical inputs.
// Reports frames sent, answered and answered in time, deadline misses, skipped frames, latency
// percentiles and the server's stage times per frame.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <absl/status/statusor.h>
#include <nlohmann/json.hpp>

#include "channel.h"
#include "hivt/v1/prediction_service.pb.h"
#include "hivt/v1/session.pb.h"
#include "scene/scenario_csv.h"

namespace hivt::client {

// Scenario steps are 100 ms apart on the session's clock, counted from this base.
inline constexpr int64_t kStepNs = 100'000'000;
inline constexpr int64_t kReplayBaseNs = 1'000'000'000;

// One scene to replay, with its map's bytes read once.
struct ReplayScene {
  std::string path;  // the scenario CSV, for messages
  scene::ScenarioFile scenario;
  std::string hd_map_json;  // sent inline once per session; empty: no map (the server picks)
};

// Reads each CSV and its map: `map_path` for every scene when given, else the one
// log_map_archive_*.json beside each CSV (none: no map).
absl::StatusOr<std::vector<ReplayScene>> LoadReplayScenes(const std::vector<std::string>& csv_paths,
                                                          const std::string& map_path);

// The agents observed at `step` (0-109), at kReplayBaseNs + step * kStepNs: each with a valid
// state there, as a tracked object with its scenario role (focal, scored, AV, other).
v1::SessionFrame FrameAtStep(const scene::ScenarioFile& scenario, int step);

// A scene as one session sends it.
struct SessionScript {
  // The scene without agents, the inline map, steps 0-49 as replay frames.
  v1::SessionOpen open;
  std::vector<v1::SessionFrame> live_frames;  // steps 50-109
};

SessionScript BuildSessionScript(const ReplayScene& scene, int frame_deadline_ms,
                                 v1::AgentSelection predict = v1::AGENT_SELECTION_ALL);

// The unary request for the live frame at `step` (50-109): the scene with the 50-step histories
// ending at `step`, without its map (the caller names it or sends it inline).
absl::StatusOr<v1::Scene> UnarySceneAtStep(const scene::ScenarioFile& scenario, int step,
                                           v1::AgentSelection predict = v1::AGENT_SELECTION_ALL);

// Server stage times of one answer, in ms, as the report groups them.
struct StageTimesMs {
  double features = 0.0;  // preprocess + map lookup
  double queue = 0.0;
  double forward = 0.0;  // the model
  double decode = 0.0;   // postprocess
  double server_total = 0.0;
};

StageTimesMs StageTimesOf(const v1::StageTimings& timings);

// What a replay measured; thread-safe.
class ReplayRecorder {
 public:
  explicit ReplayRecorder(int deadline_ms) : deadline_ms_(deadline_ms) {}

  void RecordSent();
  void RecordStreamOpened();
  // An HD map sent: its bytes inline, or named by its content id; `resend`: inline again after
  // NOT_FOUND for the id.
  void RecordMapSent(bool by_content_id, bool resend = false);
  // An answered frame: its status code (a grpc::StatusCode) and message and, for OK answers, the
  // latency from the frame's scheduled send and the server's stage times.
  void RecordAnswer(int code, double latency_ms, int skipped_frames, const StageTimesMs& stages,
                    const std::string& message = "");
  // A stream or call that failed as a whole (connection, protocol): frames in it go unanswered.
  void RecordConnectionError(const std::string& message);

  int64_t connection_errors() const;
  std::string first_connection_error() const;  // empty before the first

  // `context`: settings echoed at the top level (mode, rate, ...).
  nlohmann::json Summary(const nlohmann::json& context) const;

 private:
  const int deadline_ms_;
  mutable std::mutex mu_;
  int64_t sent_ = 0;
  int64_t answered_ = 0;
  int64_t in_time_ = 0;
  int64_t late_ = 0;
  int64_t skipped_ = 0;
  int64_t streams_ = 0;
  int64_t maps_inline_ = 0;
  int64_t maps_by_content_id_ = 0;
  int64_t maps_resent_ = 0;
  int64_t connection_errors_ = 0;
  std::string first_connection_error_;
  std::map<std::string, int64_t> refused_;            // by status code name
  std::map<std::string, std::string> first_refusal_;  // by status code name: its message
  std::vector<double> latency_ms_;
  std::vector<StageTimesMs> stages_ms_;
};

// Prints a Summary as a table.
void PrintReplayTable(const nlohmann::json& summary);

struct ReplayOptions {
  // The client's common options (main.cc).
  std::string target;
  ChannelSecurity security;
  double timeout_s = 30.0;
  bool json = false;

  std::vector<std::string> scene_paths;
  std::string map_path;
  double rate_hz = 10.0;
  int deadline_ms = 100;
  int sessions = 1;
  int frames = 0;  // live frames per session, looping the scenes; 0: each scene once
  bool unary = false;
  std::string predict = "all";  // agents to forecast: all, scored or focal
};

// Adds replay's own options to `command` (the common ones are main.cc's).
void AddReplayOptions(CLI::App* command, ReplayOptions& options);

// Runs the replay; returns the process exit code (1 on a connection error or no answer).
int RunReplay(const ReplayOptions& options);

}  // namespace hivt::client
