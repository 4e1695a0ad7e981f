#include "replay.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <thread>
#include <utility>

#include <absl/status/status.h>
#include <absl/strings/str_cat.h>
#include <grpcpp/grpcpp.h>

#include "common/status_macros.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "measurement.h"
#include "scene/scene_dir.h"
#include "scene/scene_input.h"
#include "scene_request.h"

namespace hivt::client {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kSteps = scene::kHistorySteps + scene::kFutureSteps;

std::string CodeName(int code) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

// Calls that fail for these reasons never reached a working server: the run is broken, not the
// frame refused.
bool IsConnectionFailure(grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::UNIMPLEMENTED ||
         code == grpc::StatusCode::UNAUTHENTICATED || code == grpc::StatusCode::PERMISSION_DENIED ||
         code == grpc::StatusCode::UNKNOWN;
}

std::string Describe(const char* what, const grpc::Status& status) {
  return absl::StrCat(what, ": ", CodeName(status.error_code()), ": ", status.error_message());
}

// The agent's state at scenario step `step` (0-109), or nullptr where it has none.
const scene::AgentState* StateAt(const scene::ScenarioFile& scenario, size_t agent, int step) {
  if (step >= scene::kHistorySteps) {
    const std::vector<scene::AgentState>& future = scenario.futures[agent];
    const size_t index = static_cast<size_t>(step - scene::kHistorySteps);
    return index < future.size() ? &future[index] : nullptr;
  }
  // Histories are right-aligned: the last slot is step 49.
  const std::vector<scene::AgentState>& history = scenario.scene.agents[agent].history;
  const int index = step - (scene::kHistorySteps - static_cast<int>(history.size()));
  return index >= 0 ? &history[static_cast<size_t>(index)] : nullptr;
}

absl::StatusOr<std::string> ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

Clock::duration Period(double rate_hz) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / rate_hz));
}

double MsBetween(Clock::time_point from, Clock::time_point to) {
  return std::chrono::duration<double, std::milli>(to - from).count();
}

// Which scene each pass of a session replays and how many of its live frames it sends: the
// scenes in turn from `first`, until the session has sent `frames` (0: each scene once).
std::vector<std::pair<size_t, int>> PassesOfSession(size_t scenes, size_t first, int frames) {
  std::vector<std::pair<size_t, int>> passes;
  if (frames == 0) {
    for (size_t k = 0; k < scenes; ++k) {
      passes.emplace_back((first + k) % scenes, scene::kFutureSteps);
    }
    return passes;
  }
  for (int left = frames, k = 0; left > 0; ++k) {
    const int count = std::min(left, scene::kFutureSteps);
    passes.emplace_back((first + static_cast<size_t>(k)) % scenes, count);
    left -= count;
  }
  return passes;
}

// One pass as a session: open, then `frames` live frames on schedule while a reader thread takes
// the answers.
void RunSessionPass(v1::PredictionService::Stub& stub, const SessionScript& script, int frames,
                    const ReplayOptions& options, ReplayRecorder& recorder) {
  const Clock::duration period = Period(options.rate_hz);
  grpc::ClientContext context;
  // Streams are long; this only keeps a hung server from hanging the run.
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::duration_cast<std::chrono::system_clock::duration>(
                           period * frames + std::chrono::duration<double>(options.timeout_s)));
  std::unique_ptr<grpc::ClientReaderWriter<v1::SessionRequest, v1::SessionResponse>> stream =
      stub.StreamForecasts(&context);
  v1::SessionRequest open;
  *open.mutable_open() = script.open;
  v1::SessionResponse response;
  if (!stream->Write(open) || !stream->Read(&response)) {
    recorder.RecordConnectionError(Describe("StreamForecasts open", stream->Finish()));
    return;
  }
  if (!response.has_opened()) {
    context.TryCancel();
    (void)stream->Finish();
    recorder.RecordConnectionError("StreamForecasts: the first response is not SessionOpened");
    return;
  }
  recorder.RecordStreamOpened();
  if (script.open.scene().hd_map().has_av2_map_json()) recorder.RecordMapSent(false);

  std::mutex mu;
  std::map<int64_t, Clock::time_point> scheduled_by_timestamp;
  std::thread reader([&] {
    v1::SessionResponse answer;
    while (stream->Read(&answer)) {
      const Clock::time_point answered = Clock::now();
      if (!answer.has_frame()) continue;
      const v1::FrameAnswer& frame = answer.frame();
      Clock::time_point scheduled;
      {
        std::lock_guard<std::mutex> lock(mu);
        auto it = scheduled_by_timestamp.find(frame.timestamp_ns());
        if (it == scheduled_by_timestamp.end()) continue;  // not a frame of ours: not counted
        scheduled = it->second;
        scheduled_by_timestamp.erase(it);
      }
      recorder.RecordAnswer(frame.status().code(), MsBetween(scheduled, answered),
                            frame.skipped_frames(), StageTimesOf(frame.forecast().timings()),
                            frame.status().message());
    }
  });
  const Clock::time_point start = Clock::now();
  v1::SessionRequest request;
  for (int i = 0; i < frames; ++i) {
    const Clock::time_point due = start + period * i;
    std::this_thread::sleep_until(due);
    *request.mutable_frame() = script.live_frames[static_cast<size_t>(i)];
    {
      std::lock_guard<std::mutex> lock(mu);
      scheduled_by_timestamp[request.frame().timestamp_ns()] = due;
    }
    if (!stream->Write(request)) break;  // the stream ended; Finish says why
    recorder.RecordSent();
  }
  stream->WritesDone();
  reader.join();
  const grpc::Status status = stream->Finish();
  if (!status.ok()) recorder.RecordConnectionError(Describe("StreamForecasts", status));
}

// The map of a unary scene: inline until an answer names its content id, then by that id; inline
// again after the server says it no longer holds it.
class UnaryMapSender {
 public:
  explicit UnaryMapSender(const std::string& hd_map_json) : hd_map_json_(hd_map_json) {}

  void Attach(v1::Scene* scene) {
    if (hd_map_json_.empty()) return;
    scene->set_map_source(v1::MAP_SOURCE_HD);
    std::lock_guard<std::mutex> lock(mu_);
    if (content_id_.empty()) {
      scene->mutable_hd_map()->set_av2_map_json(hd_map_json_);
    } else {
      scene->mutable_hd_map()->set_content_id(content_id_);
    }
  }
  void Learn(const v1::PredictResponse& response) {
    if (hd_map_json_.empty() || response.scenes_size() == 0) return;
    std::lock_guard<std::mutex> lock(mu_);
    if (content_id_.empty()) content_id_ = response.scenes(0).map().content_id();
  }
  void Forget() {
    std::lock_guard<std::mutex> lock(mu_);
    content_id_.clear();
  }

 private:
  const std::string& hd_map_json_;
  std::mutex mu_;
  std::string content_id_;
};

// One pass as Predict calls: each live frame's scene goes out on schedule as its own call, with
// the frame deadline as the call's deadline.
void RunUnaryPass(v1::PredictionService::Stub& stub, const ReplayScene& replay_scene,
                  const std::vector<v1::Scene>& scenes, int frames, const ReplayOptions& options,
                  ReplayRecorder& recorder) {
  struct Call {
    std::unique_ptr<grpc::ClientContext> context;
    v1::PredictRequest request;
    v1::PredictResponse response;
    Clock::time_point scheduled;
    std::chrono::system_clock::time_point deadline;  // a resend keeps the frame's
    bool named_map = false;
    bool resend = false;
  };
  UnaryMapSender map_sender(replay_scene.hd_map_json);
  std::mutex mu;
  std::condition_variable done;
  int in_flight = 0;
  // Starts (or, after NOT_FOUND for a named map, restarts inline) one call.
  std::function<void(Call*)> start_call = [&](Call* call) {
    call->context = std::make_unique<grpc::ClientContext>();
    call->context->set_deadline(call->deadline);
    call->response.Clear();
    v1::Scene* scene = call->request.mutable_scenes(0);
    scene->clear_hd_map();
    map_sender.Attach(scene);
    call->named_map = scene->hd_map().has_content_id();
    if (scene->has_hd_map()) recorder.RecordMapSent(call->named_map, call->resend);
    stub.async()->Predict(
        call->context.get(), &call->request, &call->response,
        [&, call](const grpc::Status& status) {
          const Clock::time_point answered = Clock::now();
          if (status.error_code() == grpc::StatusCode::NOT_FOUND && call->named_map) {
            map_sender.Forget();
            call->resend = true;
            start_call(call);
            return;
          }
          if (IsConnectionFailure(status.error_code())) {
            recorder.RecordConnectionError(Describe("Predict", status));
          } else if (status.ok()) {
            map_sender.Learn(call->response);
            recorder.RecordAnswer(0, MsBetween(call->scheduled, answered), 0,
                                  call->response.scenes_size() > 0
                                      ? StageTimesOf(call->response.scenes(0).timings())
                                      : StageTimesMs{});
          } else {
            recorder.RecordAnswer(status.error_code(), 0.0, 0, {}, status.error_message());
          }
          delete call;
          std::lock_guard<std::mutex> lock(mu);
          --in_flight;
          done.notify_all();
        });
  };
  const Clock::duration period = Period(options.rate_hz);
  const Clock::time_point start = Clock::now();
  for (int i = 0; i < frames; ++i) {
    const Clock::time_point due = start + period * i;
    std::this_thread::sleep_until(due);
    auto* call = new Call;
    *call->request.add_scenes() = scenes[static_cast<size_t>(i)];
    call->scheduled = due;
    call->deadline =
        std::chrono::system_clock::now() + std::chrono::milliseconds(options.deadline_ms);
    {
      std::lock_guard<std::mutex> lock(mu);
      ++in_flight;
    }
    recorder.RecordSent();
    start_call(call);
  }
  std::unique_lock<std::mutex> lock(mu);
  done.wait(lock, [&] { return in_flight == 0; });
}

void RunSession(const std::vector<ReplayScene>& scenes, const std::vector<SessionScript>& scripts,
                const std::vector<std::vector<v1::Scene>>& unary_scenes,
                const std::shared_ptr<grpc::Channel>& channel, size_t session,
                const ReplayOptions& options, ReplayRecorder& recorder) {
  auto stub = v1::PredictionService::NewStub(channel);
  for (const auto& [scene, frames] : PassesOfSession(scenes.size(), session, options.frames)) {
    if (options.unary) {
      RunUnaryPass(*stub, scenes[scene], unary_scenes[scene], frames, options, recorder);
    } else {
      RunSessionPass(*stub, scripts[scene], frames, options, recorder);
    }
    if (recorder.connection_errors() > 0) return;  // the report says why; more would repeat it
  }
}

nlohmann::json StatsJson(const LatencyStats& stats) {
  return {{"count", stats.count}, {"mean", stats.mean}, {"p50", stats.p50},
          {"p90", stats.p90},     {"p99", stats.p99},   {"max", stats.max}};
}

double Percent(int64_t part, int64_t whole) {
  return whole > 0 ? 100.0 * static_cast<double>(part) / static_cast<double>(whole) : 0.0;
}

}  // namespace

absl::StatusOr<std::vector<ReplayScene>> LoadReplayScenes(const std::vector<std::string>& csv_paths,
                                                          const std::string& map_path) {
  std::string shared_map;
  if (!map_path.empty()) {
    HIVT_ASSIGN_OR_RETURN(shared_map, ReadBytes(map_path));
  }
  std::vector<ReplayScene> scenes;
  for (const std::string& path : csv_paths) {
    ReplayScene replay_scene;
    replay_scene.path = path;
    HIVT_ASSIGN_OR_RETURN(replay_scene.scenario, scene::ReadScenarioCsv(path));
    if (!map_path.empty()) {
      replay_scene.hd_map_json = shared_map;
    } else {
      absl::StatusOr<fs::path> map_file = scene::FindHdMapFile(fs::path(path).parent_path());
      if (map_file.ok()) {
        HIVT_ASSIGN_OR_RETURN(replay_scene.hd_map_json, ReadBytes(*map_file));
      } else if (!absl::IsNotFound(map_file.status())) {
        return map_file.status();
      }
    }
    scenes.push_back(std::move(replay_scene));
  }
  return scenes;
}

v1::SessionFrame FrameAtStep(const scene::ScenarioFile& scenario, int step) {
  v1::SessionFrame frame;
  frame.set_timestamp_ns(kReplayBaseNs + step * kStepNs);
  for (size_t a = 0; a < scenario.scene.agents.size(); ++a) {
    const scene::AgentState* state = StateAt(scenario, a, step);
    if (state == nullptr || !state->valid) continue;
    const scene::AgentInput& agent = scenario.scene.agents[a];
    v1::TrackedObject* object = frame.add_objects();
    object->set_track_id(agent.track_id);
    object->set_object_type(ObjectTypeToProto(agent.object_type));
    object->set_role(RoleToProto(agent.role));
    object->set_x(state->x_m);
    object->set_y(state->y_m);
    if (state->heading_rad) object->set_heading_rad(*state->heading_rad);
    if (state->velocity_x_mps) object->set_velocity_x_mps(*state->velocity_x_mps);
    if (state->velocity_y_mps) object->set_velocity_y_mps(*state->velocity_y_mps);
  }
  return frame;
}

SessionScript BuildSessionScript(const ReplayScene& replay_scene, int frame_deadline_ms,
                                 v1::AgentSelection predict) {
  SessionScript script;
  v1::Scene* scene = script.open.mutable_scene();
  // The scene's fields as a unary request has them (SceneFromScenario), without its agents; only
  // reading a map file can fail there, and none is named.
  SceneRequestOptions request_options;
  request_options.predict_agents = predict;
  *scene = SceneFromScenario(replay_scene.scenario, request_options).value();
  scene->clear_agents();
  if (!replay_scene.hd_map_json.empty()) {
    scene->set_map_source(v1::MAP_SOURCE_HD);
    scene->mutable_hd_map()->set_av2_map_json(replay_scene.hd_map_json);
  }
  script.open.set_frame_deadline_ms(frame_deadline_ms);
  for (int step = 0; step < scene::kHistorySteps; ++step) {
    *script.open.add_replay_frames() = FrameAtStep(replay_scene.scenario, step);
  }
  for (int step = scene::kHistorySteps; step < kSteps; ++step) {
    script.live_frames.push_back(FrameAtStep(replay_scene.scenario, step));
  }
  return script;
}

absl::StatusOr<v1::Scene> UnarySceneAtStep(const scene::ScenarioFile& scenario, int step,
                                           v1::AgentSelection predict) {
  if (step < scene::kNowStep || step >= kSteps) {
    return absl::InvalidArgumentError(
        absl::StrCat("step ", step, " is outside ", scene::kNowStep, "-", kSteps - 1));
  }
  scene::ScenarioFile window = scenario;
  for (size_t a = 0; a < window.scene.agents.size(); ++a) {
    std::vector<scene::AgentState> history;
    history.reserve(scene::kHistorySteps);
    for (int s = step - scene::kNowStep; s <= step; ++s) {
      const scene::AgentState* state = StateAt(scenario, a, s);
      history.push_back(state != nullptr ? *state : scene::AgentState{});
    }
    window.scene.agents[a].history = std::move(history);
  }
  SceneRequestOptions request_options;
  request_options.predict_agents = predict;
  return SceneFromScenario(window, request_options);
}

StageTimesMs StageTimesOf(const v1::StageTimings& timings) {
  StageTimesMs ms;
  ms.features = (timings.preprocess_seconds() + timings.map_lookup_seconds()) * 1e3;
  ms.queue = timings.queue_seconds() * 1e3;
  ms.forward = timings.model_seconds() * 1e3;
  ms.decode = timings.postprocess_seconds() * 1e3;
  ms.server_total = timings.total_seconds() * 1e3;
  return ms;
}

void ReplayRecorder::RecordSent() {
  std::lock_guard<std::mutex> lock(mu_);
  ++sent_;
}

void ReplayRecorder::RecordStreamOpened() {
  std::lock_guard<std::mutex> lock(mu_);
  ++streams_;
}

void ReplayRecorder::RecordMapSent(bool by_content_id, bool resend) {
  std::lock_guard<std::mutex> lock(mu_);
  ++(by_content_id ? maps_by_content_id_ : maps_inline_);
  if (resend) ++maps_resent_;
}

void ReplayRecorder::RecordAnswer(int code, double latency_ms, int skipped_frames,
                                  const StageTimesMs& stages, const std::string& message) {
  std::lock_guard<std::mutex> lock(mu_);
  ++answered_;
  skipped_ += skipped_frames;
  if (code != 0) {
    const std::string name = CodeName(code);
    ++refused_[name];
    first_refusal_.try_emplace(name, message);
    return;
  }
  latency_ms_.push_back(latency_ms);
  stages_ms_.push_back(stages);
  if (latency_ms <= deadline_ms_) {
    ++in_time_;
  } else {
    ++late_;
  }
}

void ReplayRecorder::RecordConnectionError(const std::string& message) {
  std::lock_guard<std::mutex> lock(mu_);
  if (connection_errors_++ == 0) first_connection_error_ = message;
}

int64_t ReplayRecorder::connection_errors() const {
  std::lock_guard<std::mutex> lock(mu_);
  return connection_errors_;
}

std::string ReplayRecorder::first_connection_error() const {
  std::lock_guard<std::mutex> lock(mu_);
  return first_connection_error_;
}

nlohmann::json ReplayRecorder::Summary(const nlohmann::json& context) const {
  std::lock_guard<std::mutex> lock(mu_);
  nlohmann::json out = context;
  const auto exceeded = refused_.find("DEADLINE_EXCEEDED");
  const int64_t deadline_exceeded = exceeded == refused_.end() ? 0 : exceeded->second;
  out["streams"] = streams_;
  out["connection_errors"] = connection_errors_;
  out["frames"] = {
      {"sent", sent_},
      {"answered", answered_},
      {"answered_pct", Percent(answered_, sent_)},
      {"ok", static_cast<int64_t>(latency_ms_.size())},
      {"in_time", in_time_},
      {"in_time_pct", Percent(in_time_, sent_)},
      // Late OK answers and frames refused because their deadline passed first.
      {"deadline_misses", late_ + deadline_exceeded},
      {"late", late_},
      {"skipped", skipped_},
      // Neither answered nor counted as skipped by a later answer: the stream ended first.
      {"unanswered", std::max<int64_t>(0, sent_ - answered_ - skipped_)},
      {"refused", refused_},
      {"first_refusal", first_refusal_}};
  out["hd_maps_sent"] = {{"inline", maps_inline_},
                         {"by_content_id", maps_by_content_id_},
                         {"resent_after_not_found", maps_resent_}};
  out["latency_ms"] = StatsJson(SummarizeLatencies(latency_ms_));
  const auto stage = [&](double StageTimesMs::*field) {
    std::vector<double> values;
    values.reserve(stages_ms_.size());
    for (const StageTimesMs& stages : stages_ms_) values.push_back(stages.*field);
    return SummarizeLatencies(std::move(values));
  };
  std::vector<double> other;
  other.reserve(stages_ms_.size());
  for (size_t i = 0; i < stages_ms_.size(); ++i) {
    other.push_back(latency_ms_[i] - stages_ms_[i].server_total);
  }
  // One row per stage, in the order a frame passes them; "other" is the client's side: the
  // latency less the server's total (network, serialisation, waiting to be read).
  out["stages_ms"] = nlohmann::json::array(
      {{{"stage", "features"}, {"stats", StatsJson(stage(&StageTimesMs::features))}},
       {{"stage", "queue"}, {"stats", StatsJson(stage(&StageTimesMs::queue))}},
       {{"stage", "forward"}, {"stats", StatsJson(stage(&StageTimesMs::forward))}},
       {{"stage", "decode"}, {"stats", StatsJson(stage(&StageTimesMs::decode))}},
       {{"stage", "server_total"}, {"stats", StatsJson(stage(&StageTimesMs::server_total))}},
       {{"stage", "other"}, {"stats", StatsJson(SummarizeLatencies(std::move(other)))}}});
  return out;
}

void PrintReplayTable(const nlohmann::json& s) {
  const nlohmann::json& f = s["frames"];
  const bool unary = s["mode"] == "unary";
  std::printf("replay: %s, %d session(s), %.1f Hz, deadline %d ms, %zu scene(s)",
              unary ? "unary Predict calls" : "StreamForecasts sessions", s["sessions"].get<int>(),
              s["rate_hz"].get<double>(), s["deadline_ms"].get<int>(), s["scenes"].size());
  if (!unary) std::printf(", %lld stream(s)", s["streams"].get<long long>());
  const nlohmann::json& maps = s["hd_maps_sent"];
  std::printf("\nhd maps     %lld inline, %lld by content id (%lld resent after NOT_FOUND)\n",
              maps["inline"].get<long long>(), maps["by_content_id"].get<long long>(),
              maps["resent_after_not_found"].get<long long>());
  std::printf(
      "frames      sent %lld  answered %lld (%.1f %%)  in time %lld (%.1f %%)  "
      "skipped %lld  unanswered %lld\n",
      f["sent"].get<long long>(), f["answered"].get<long long>(), f["answered_pct"].get<double>(),
      f["in_time"].get<long long>(), f["in_time_pct"].get<double>(), f["skipped"].get<long long>(),
      f["unanswered"].get<long long>());
  std::printf("misses      %lld past the deadline (%lld answered late)\n",
              f["deadline_misses"].get<long long>(), f["late"].get<long long>());
  std::printf("refused    ");
  if (f["refused"].empty()) std::printf(" none");
  for (const auto& [code, count] : f["refused"].items()) {
    std::printf(" %s %lld", code.c_str(), count.get<long long>());
  }
  std::printf("\n");
  for (const auto& [code, message] : f["first_refusal"].items()) {
    std::printf("            first %s: %s\n", code.c_str(), message.get<std::string>().c_str());
  }
  std::printf("connection errors %lld\n", s["connection_errors"].get<long long>());
  const nlohmann::json& latency = s["latency_ms"];
  std::printf(
      "latency ms  p50 %.3f  p90 %.3f  p99 %.3f  max %.3f  (OK answers, from the "
      "scheduled send)\n",
      latency["p50"].get<double>(), latency["p90"].get<double>(), latency["p99"].get<double>(),
      latency["max"].get<double>());
  std::printf("%-14s %9s %9s %9s %9s %9s\n", "stage ms", "mean", "p50", "p90", "p99", "max");
  for (const nlohmann::json& row : s["stages_ms"]) {
    const nlohmann::json& stats = row["stats"];
    std::printf("%-14s %9.3f %9.3f %9.3f %9.3f %9.3f\n", row["stage"].get<std::string>().c_str(),
                stats["mean"].get<double>(), stats["p50"].get<double>(), stats["p90"].get<double>(),
                stats["p99"].get<double>(), stats["max"].get<double>());
  }
}

void AddReplayOptions(CLI::App* command, ReplayOptions& options) {
  command->add_option("--scene", options.scene_paths, "AV2 scenario.csv (repeat for more)")
      ->required()
      ->check(CLI::ExistingFile);
  command
      ->add_option("--map", options.map_path,
                   "AV2 map JSON for every scene (default: the one beside each CSV)")
      ->check(CLI::ExistingFile);
  command->add_option("--rate", options.rate_hz, "live frames per second per session")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 1000.0));
  command
      ->add_option("--deadline-ms", options.deadline_ms,
                   "each frame's answer is due this long after it is sent (the session's "
                   "frame_deadline_ms; with --unary the call's deadline)")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  command->add_option("--sessions", options.sessions, "concurrent sessions, one stream each")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  command
      ->add_option("--frames", options.frames,
                   "live frames per session, looping the scenes (default: each scene once)")
      ->check(CLI::Range(1, 1 << 24));
  command->add_option("--predict", options.predict, "agents to forecast: all, scored or focal")
      ->capture_default_str()
      ->check(CLI::IsMember({"all", "scored", "focal"}));
  command->add_flag("--unary", options.unary,
                    "the same frames as Predict calls (histories ending at each frame)");
}

int RunReplay(const ReplayOptions& options) {
  absl::StatusOr<std::vector<ReplayScene>> scenes =
      LoadReplayScenes(options.scene_paths, options.map_path);
  if (!scenes.ok()) {
    std::fprintf(stderr, "error: %s\n", scenes.status().ToString().c_str());
    return kExitFailure;
  }
  std::vector<SessionScript> scripts;
  std::vector<std::vector<v1::Scene>> unary_scenes(scenes->size());
  for (size_t i = 0; i < scenes->size(); ++i) {
    if (!options.unary) {
      scripts.push_back(BuildSessionScript((*scenes)[i], options.deadline_ms,
                                           AgentSelectionFromName(options.predict)));
      continue;
    }
    for (int step = scene::kHistorySteps; step < kSteps; ++step) {
      absl::StatusOr<v1::Scene> scene =
          UnarySceneAtStep((*scenes)[i].scenario, step, AgentSelectionFromName(options.predict));
      if (!scene.ok()) {
        std::fprintf(stderr, "error: %s\n", scene.status().ToString().c_str());
        return kExitFailure;
      }
      unary_scenes[i].push_back(*std::move(scene));
    }
  }
  // A connection per session, as separate planners have: one connection's stream limit and
  // flow control are not shared between them.
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (int s = 0; s < options.sessions; ++s) {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(64 << 20);
    args.SetMaxSendMessageSize(64 << 20);
    args.SetInt("hivt.replay_session", s);  // distinct arguments: a connection of its own
    absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
        MakeChannel(options.target, options.security, args);
    if (!channel.ok()) {
      std::fprintf(stderr, "error: %s\n", channel.status().ToString().c_str());
      return kExitFailure;
    }
    channels.push_back(*std::move(channel));
  }
  ReplayRecorder recorder(options.deadline_ms);
  std::vector<std::thread> sessions;
  sessions.reserve(static_cast<size_t>(options.sessions));
  for (int s = 0; s < options.sessions; ++s) {
    sessions.emplace_back([&, s] {
      RunSession(*scenes, scripts, unary_scenes, channels[static_cast<size_t>(s)],
                 static_cast<size_t>(s), options, recorder);
    });
  }
  for (std::thread& session : sessions) session.join();

  nlohmann::json context = {
      {"mode", options.unary ? "unary" : "session"},
      {"target", options.target},
      {"sessions", options.sessions},
      {"rate_hz", options.rate_hz},
      {"deadline_ms", options.deadline_ms},
      {"frames_per_session", options.frames > 0
                                 ? options.frames
                                 : scene::kFutureSteps * static_cast<int>(scenes->size())},
      {"scenes", options.scene_paths}};
  const nlohmann::json summary = recorder.Summary(context);
  if (options.json) {
    std::printf("%s\n", summary.dump(2).c_str());
  } else {
    PrintReplayTable(summary);
  }
  if (recorder.connection_errors() > 0) {
    std::fprintf(stderr, "error: %lld connection error(s); the first: %s\n",
                 static_cast<long long>(recorder.connection_errors()),
                 recorder.first_connection_error().c_str());
    return kExitFailure;
  }
  return summary["frames"]["answered"].get<int64_t>() > 0 ? kExitOk : kExitFailure;
}

}  // namespace hivt::client
