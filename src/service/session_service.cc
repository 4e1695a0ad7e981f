#include "service/session_service.h"

#include <atomic>
#include <deque>
#include <exception>
#include <list>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include <absl/random/random.h>
#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/strip.h>
#include <absl/time/clock.h>
#include <spdlog/spdlog.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "map/hd_map_store.h"
#include "scene/mode_ids.h"
#include "scene/track_history.h"
#include "service/frames.h"
#include "service/grpc_status.h"
#include "service/proto_convert.h"

namespace hivt::service {
namespace {

// Answers waiting for the transport before the session stops reading: a client that sends
// frames but does not read its answers holds at most this many.
constexpr size_t kMaxQueuedAnswers = 4;
constexpr char kRetryAfterKey[] = "retry-after-ms";
// The retry hint when every session slot is taken: sessions last minutes to hours, so a slot
// frees at no predictable time; a second keeps reconnecting planners from spinning.
constexpr absl::Duration kFullRetryAfter = absl::Seconds(1);

double Seconds(absl::Duration duration) { return absl::ToDoubleSeconds(duration); }

void ToProto(const absl::Status& status, v1::FrameStatus* out) {
  out->set_code(static_cast<int>(status.code()));
  out->set_reason(std::string(ErrorReasonName(ReasonOf(status))));
  out->set_message(CapMessage(status.message()));
}

absl::Status InternalFromException(absl::string_view stage, const std::exception& e) {
  return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                   absl::StrCat(stage, " failed: ", e.what()));
}

// A replayed frame's error names its place in the open ("open.replay_frames[3].timestamp_ns"),
// not "frame" as a live frame's does.
absl::Status InReplay(const absl::Status& status, const std::string& field) {
  if (status.ok()) return status;
  absl::string_view detail = StatusDetail(status);
  if (!absl::ConsumePrefix(&detail, "frame")) return WithParentField(status, field);
  return MakeError(status.code(), ReasonOf(status), absl::StrCat(field, detail));
}

std::string NewSessionId() {
  absl::BitGen bits;
  return absl::StrFormat("%016x", absl::Uniform<uint64_t>(bits));
}

}  // namespace

// One stream. Every decision is taken under mu_ and acted on after it is released (gRPC may run
// a reaction inline, and the batcher may answer inside Submit), through Effects. The reactor
// finishes only once nothing of it is outstanding (the open's task, a forecast, the idle timer,
// a write), so OnDone may delete it.
class SessionService::Session final
    : public grpc::ServerBidiReactor<v1::SessionRequest, v1::SessionResponse> {
 public:
  Session(SessionService& service, grpc::CallbackServerContext* context)
      : service_(service),
        context_(context),
        modes_(scene::ModeIdOptions{service.options_.mode_match_threshold_m}) {}

  void Start() {
    absl::Status refusal;
    if (!service_.Admit(this, &refusal)) {
      if (refusal.code() == absl::StatusCode::kResourceExhausted) {
        context_->AddTrailingMetadata(kRetryAfterKey,
                                      std::to_string(absl::ToInt64Milliseconds(kFullRetryAfter)));
      }
      end_status_ = refusal;
      // Finished once gRPC holds the reactor: a Finish inside the handler drops the trailers.
      Enter();
      service_.cpu_.Schedule([this] {
        Finish(ToGrpcStatus(end_status_));
        Leave();
      });
      return;
    }
    admitted_ = true;
    StartRead(&request_);
  }

  void OnReadDone(bool ok) override {
    Effects effects;
    {
      hivt::MutexLock lock(&mu_);
      try {
        ReadLocked(ok, effects);
      } catch (const std::exception& e) {
        // Ends the stream once what it owes is answered (without NextLocked it would hang).
        effects = Effects();
        EndLocked(InternalFromException("reading a frame", e));
        NextLocked(effects);
      }
    }
    Run(std::move(effects));
  }

  void OnWriteDone(bool ok) override {
    Effects effects;
    {
      hivt::MutexLock lock(&mu_);
      writing_ = false;
      writes_.pop_front();
      if (!ok) {
        // The client is gone: nothing more can be delivered.
        transport_broken_ = true;
        EndLocked(absl::CancelledError("the client stopped reading"));
      }
      NextLocked(effects);
    }
    Run(std::move(effects));
  }

  void OnCancel() override {
    Effects effects;
    serving::DynamicBatcher::Ticket ticket = serving::DynamicBatcher::kNoTicket;
    {
      hivt::MutexLock lock(&mu_);
      transport_broken_ = true;
      EndLocked(absl::CancelledError("the client cancelled the session"));
      ticket = ticket_;
      NextLocked(effects);
    }
    if (ticket != serving::DynamicBatcher::kNoTicket) service_.batcher_.Cancel(ticket);
    Run(std::move(effects));
  }

  void OnDone() override {
    service_.metrics_.RecordStreamEnd(serving::Method::kStreamForecasts, end_status_);
    if (admitted_) {
      service_.metrics_.ForSessions().AddBytes(-accounted_bytes_);
      service_.Release(this);
      hivt::MutexLock lock(&mu_);
      spdlog::debug("session_closed id={} frames={} status={}", session_id_, frames_received_,
                    CapMessage(end_status_.ToString()));
    }
    Leave();  // gRPC's visit
  }

  // From SessionService::BeginDrain, under its lock: the session's own work happens on the CPU
  // scheduler, since finishing may delete the session and so take that lock again.
  void BeginDrain() {
    hivt::MutexLock lock(&mu_);
    ++outstanding_;
    Enter();
    service_.cpu_.Schedule([this] {
      Effects effects;
      {
        hivt::MutexLock inner(&mu_);
        --outstanding_;
        EndLocked(MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                            "the server is draining; reconnect elsewhere with replay_frames"));
        NextLocked(effects);
      }
      Run(std::move(effects));
      Leave();
    });
  }

 private:
  // A frame accepted for a forecast: its scene and what its answer needs.
  struct Frame {
    int64_t timestamp_ns = 0;
    absl::Time received;
    absl::Time deadline;  // its answer's
    scene::SceneInput scene;
    ResponseFrame response_frame;
    double tracks_s = 0.0;
    int skipped_before = 0;  // frames it replaced while waiting
    std::list<v1::SessionResponse>::iterator slot;
  };
  // What to do once mu_ is released, in this order.
  struct Effects {
    std::optional<Frame> submit;
    const v1::SessionResponse* write = nullptr;
    bool read = false;
    std::optional<grpc::Status> finish;
  };

  // The session is deleted once nothing runs in it any more: gRPC's visit ends in OnDone, and
  // each task of ours (the open, a forecast, the idle timer, a drain) holds one from when it is
  // handed out until its last statement, so that a Finish one of them causes cannot delete the
  // session under another that is still returning.
  void Enter() { visits_.fetch_add(1, std::memory_order_relaxed); }
  void Leave() {
    if (visits_.fetch_sub(1, std::memory_order_acq_rel) == 1) delete this;
  }
  // A visit that ends inside another (a timer cancelled by a running task): never the last.
  void LeaveStillVisited() { visits_.fetch_sub(1, std::memory_order_relaxed); }

  void Run(Effects effects) {
    if (effects.submit) Submit(*std::move(effects.submit));
    if (effects.write != nullptr) StartWrite(effects.write);
    if (effects.read) StartRead(&request_);
    if (effects.finish) Finish(*effects.finish);
  }

  void ReadLocked(bool ok, Effects& effects) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    reading_ = false;
    if (!ok) {
      // Half-close (or the transport went): the frames read so far are still answered.
      reads_done_ = true;
      EndLocked(absl::OkStatus(), /*drop_waiting=*/false);
      NextLocked(effects);
      return;
    }
    if (!open_started_) {
      if (!request_.has_open()) {
        EndLocked(InvalidArgument(ErrorReason::kInvalidRequest, "open",
                                  "the first message of a session must be its open"));
        NextLocked(effects);
        return;
      }
      open_started_ = true;
      ++outstanding_;
      auto open = std::make_shared<v1::SessionOpen>(std::move(*request_.mutable_open()));
      // The open may parse a map of megabytes: not on a gRPC thread.
      Enter();
      service_.cpu_.Schedule([this, open] {
        HandleOpen(*open);
        Leave();
      });
      return;
    }
    if (request_.has_open()) {
      EndLocked(InvalidArgument(ErrorReason::kInvalidRequest, "open",
                                "a second open; a session has one, as its first message"));
    } else if (!request_.has_frame()) {
      EndLocked(InvalidArgument(ErrorReason::kInvalidRequest, "kind", "neither open nor frame"));
    } else if (!ending_) {
      HandleFrameLocked(request_.frame(), absl::Now(), effects);
    }
    NextLocked(effects);
  }

  void HandleOpen(const v1::SessionOpen& open) {
    Effects effects;
    absl::Status status;
    std::shared_ptr<const map::HdMap> pinned;
    std::string pinned_id;
    try {
      status = PinMap(open, &pinned, &pinned_id);
    } catch (const std::exception& e) {
      status = InternalFromException("opening the session", e);
    }
    {
      hivt::MutexLock lock(&mu_);
      --outstanding_;
      if (status.ok() && !ending_) {
        try {
          status = OpenLocked(open, std::move(pinned), pinned_id);
        } catch (const std::exception& e) {
          status = InternalFromException("opening the session", e);
        }
      }
      if (!status.ok()) {
        EndLocked(status);
      } else if (!ending_) {
        ArmIdleTimerLocked();
      }
      NextLocked(effects);
    }
    Run(std::move(effects));
  }

  // The open's HD map, parsed (an inline one, once) or taken from the store, held by the session
  // for its life. A named map the store does not hold ends the session NOT_FOUND: a fallback would
  // last as long as the session.
  absl::Status PinMap(const v1::SessionOpen& open, std::shared_ptr<const map::HdMap>* pinned,
                      std::string* pinned_id) {
    const v1::Scene& scene = open.scene();
    if (!scene.has_hd_map() || scene.map_source() == v1::MAP_SOURCE_NONE ||
        scene.map_source() == v1::MAP_SOURCE_OSM || scene.map_source() == v1::MAP_SOURCE_LANELET2) {
      return absl::OkStatus();
    }
    const v1::HdMap& hd_map = scene.hd_map();
    if (service_.hd_maps_ == nullptr) {
      return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                       "open.scene.hd_map: this server holds no HD maps");
    }
    switch (hd_map.source_case()) {
      case v1::HdMap::kAv2MapJson: {
        absl::StatusOr<map::HdMapStore::Inserted> inserted =
            service_.hd_maps_->Insert(hd_map.av2_map_json());
        if (!inserted.ok()) {
          return MakeError(
              inserted.status().code(), ErrorReason::kInvalidMap,
              absl::StrCat("open.scene.hd_map.av2_map_json: ", StatusDetail(inserted.status())));
        }
        service_.metrics_.ForInlineMaps().OnInlineMapCheck(
            scene::MapSource::kHd,
            inserted->parsed ? serving::InlineMapCheck::kParsed : serving::InlineMapCheck::kSame);
        *pinned = inserted->map;
        *pinned_id = inserted->map_id;
        return absl::OkStatus();
      }
      case v1::HdMap::kLogMapId:
      case v1::HdMap::kContentId: {
        const bool by_content = hd_map.source_case() == v1::HdMap::kContentId;
        const std::string& id = by_content ? hd_map.content_id() : hd_map.log_map_id();
        const char* field =
            by_content ? "open.scene.hd_map.content_id" : "open.scene.hd_map.log_map_id";
        absl::StatusOr<std::shared_ptr<const map::HdMap>> held =
            by_content ? service_.hd_maps_->GetByContentId(id) : service_.hd_maps_->Get(id);
        if (by_content) {
          service_.metrics_.ForInlineMaps().OnInlineMapCheck(
              scene::MapSource::kHd,
              held.ok() ? serving::InlineMapCheck::kSame : serving::InlineMapCheck::kNotFound);
        }
        if (!held.ok()) {
          return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                           absl::StrCat(field, ": ", id, " not held; send the map inline"));
        }
        *pinned = *std::move(held);
        *pinned_id = id;
        return absl::OkStatus();
      }
      case v1::HdMap::SOURCE_NOT_SET:
        return absl::OkStatus();
    }
    return absl::OkStatus();
  }

  absl::Status OpenLocked(const v1::SessionOpen& open, std::shared_ptr<const map::HdMap> pinned,
                          const std::string& pinned_id) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const SessionOptions& options = service_.options_;
    CallerFrame caller;
    HIVT_ASSIGN_OR_RETURN(scene_, SceneSettingsFromProto(open.scene(), "open.scene", &caller));
    HIVT_RETURN_IF_ERROR(scene::ValidateSceneSettings(scene_, "open.scene", service_.limits_));
    HIVT_RETURN_IF_ERROR(
        SettleSessionFrame("open.scene", caller, service_.regions_, &scene_, &session_frame_));
    service_.metrics_.RecordRegionResolution(session_frame_.resolution);
    if (open.scene().agents_size() > 0) {
      return InvalidArgument(ErrorReason::kInvalidScene, "open.scene.agents",
                             "a session's agents come in its frames; the open has none");
    }
    if (open.frame_deadline_ms() < 0 || open.frame_deadline_ms() > kMaxSessionFrameDeadlineMs) {
      return InvalidArgument(
          ErrorReason::kInvalidRequest, "open.frame_deadline_ms",
          absl::StrCat(open.frame_deadline_ms(), " is outside 0-", kMaxSessionFrameDeadlineMs,
                       " (0: the server's default)"));
    }
    if (open.replay_frames_size() > options.max_replay_frames) {
      return InvalidArgument(
          ErrorReason::kInvalidRequest, "open.replay_frames",
          absl::StrCat(open.replay_frames_size(), " frames exceed the limit of ",
                       options.max_replay_frames, " (sessions.max_replay_frames)"));
    }
    frame_deadline_ = open.frame_deadline_ms() == 0 ? options.frame_deadline
                                                    : absl::Milliseconds(open.frame_deadline_ms());
    scene_.hd_map_json.clear();
    scene_.hd_map_id.clear();
    scene_.hd_map_content_id.clear();
    // A Lanelet2 map stays as sent (name, content id or bytes): each frame resolves it in the
    // session's frame, an inline one from the store after the first (its bytes recognised).
    pinned_bytes_ = static_cast<int64_t>(scene_.lanelet2_xml.size());
    if (pinned != nullptr) {
      pinned_bytes_ += static_cast<int64_t>(pinned->ApproximateBytes());
      scene_.hd_map_pinned = std::move(pinned);
      scene_.hd_map_pinned_id = pinned_id;
    }
    scene::TrackHistoryOptions track_options;
    track_options.max_interpolation_gap_ns =
        absl::ToInt64Nanoseconds(options.max_interpolation_gap);
    track_options.track_timeout_ns = absl::ToInt64Nanoseconds(options.track_timeout);
    track_options.max_speed_mps = options.max_speed_mps;
    track_options.max_tracks = options.max_tracks;
    track_options.max_objects_per_frame = service_.limits_.max_agents_per_scene;
    track_options.max_track_id_bytes = service_.limits_.max_track_id_bytes;
    tracks_.emplace(track_options);
    for (int i = 0; i < open.replay_frames_size(); ++i) {
      const std::string field = absl::StrCat("open.replay_frames[", i, "]");
      HIVT_ASSIGN_OR_RETURN(scene::TrackedFrame frame,
                            TrackedFrameOf(open.replay_frames(i), field));
      HIVT_RETURN_IF_ERROR(InReplay(tracks_->Apply(frame).status(), field));
    }
    if (open.has_previous_forecast() && !tracks_->empty() && !session_frame_.caller.converts()) {
      HIVT_RETURN_IF_ERROR(modes_.Seed(tracks_->last_timestamp_ns(),
                                       AgentForecastsFromProto(open.previous_forecast())));
    }
    HIVT_RETURN_IF_ERROR(CheckBytesLocked());
    opened_ = true;
    last_frame_at_ = absl::Now();
    session_id_ = NewSessionId();

    if (!session_frame_.region.empty()) {
      // Sent with the open's answer, the stream's first message.
      context_->AddInitialMetadata(kRegionMetadataKey, session_frame_.region);
    }
    v1::SessionOpened* opened = PushAnswerLocked()->mutable_opened();
    opened->set_session_id(session_id_);
    opened->set_region(session_frame_.region);
    opened->set_max_tracks(options.max_tracks);
    opened->set_frame_deadline_ms(static_cast<int>(absl::ToInt64Milliseconds(frame_deadline_)));
    opened->set_idle_timeout_ms(static_cast<int>(absl::ToInt64Milliseconds(options.idle_timeout)));
    if (scene_.hd_map_pinned != nullptr) {
      v1::MapUsed* map = opened->mutable_map();
      map->set_source(v1::MAP_SOURCE_HD);
      const bool by_content = absl::StartsWith(pinned_id, "sha256:");
      if (by_content) {
        map->set_content_id(pinned_id);
      } else {
        map->set_name(pinned_id);
      }
      map->set_region(session_frame_.region);
    }
    spdlog::info(
        "session_opened id={} scene={} region={} map={} replay_frames={} tracks={}", session_id_,
        scene_.scene_id, session_frame_.region,
        scene_.hd_map_pinned != nullptr ? pinned_id : std::string(MapSourceName(scene_.map_source)),
        open.replay_frames_size(), tracks_->live_tracks());
    return absl::OkStatus();
  }

  // The frame's objects in the session's core frame (a WGS84 session's converted here), with the
  // grid factors of the objects for the answer.
  absl::StatusOr<scene::TrackedFrame> TrackedFrameOf(const v1::SessionFrame& in,
                                                     const std::string& field,
                                                     ResponseFrame* response_frame = nullptr)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    HIVT_ASSIGN_OR_RETURN(scene::TrackedFrame frame, FromProto(in, field));
    ResponseFrame converted = session_frame_;
    if (converted.caller.converts()) {
      // One state per object, through the same edge conversion as a Predict scene.
      scene::SceneInput objects;
      objects.agents.resize(frame.objects.size());
      for (size_t i = 0; i < frame.objects.size(); ++i) {
        const scene::TrackedObject& object = frame.objects[i];
        scene::AgentState state;
        state.valid = true;
        state.x_m = object.x_m;
        state.y_m = object.y_m;
        state.heading_rad = object.heading_rad;
        state.velocity_x_mps = object.velocity_x_mps;
        state.velocity_y_mps = object.velocity_y_mps;
        objects.agents[i].track_id = object.track_id;
        objects.agents[i].history.push_back(state);
      }
      HIVT_RETURN_IF_ERROR(StatesToSessionFrame(field, service_.regions_, &objects, &converted));
      for (size_t i = 0; i < frame.objects.size(); ++i) {
        scene::TrackedObject& object = frame.objects[i];
        const scene::AgentState& state = objects.agents[i].history.back();
        object.x_m = state.x_m;
        object.y_m = state.y_m;
        object.heading_rad = state.heading_rad;
        object.velocity_x_mps = state.velocity_x_mps;
        object.velocity_y_mps = state.velocity_y_mps;
      }
    }
    if (response_frame != nullptr) *response_frame = std::move(converted);
    return frame;
  }

  void HandleFrameLocked(const v1::SessionFrame& in, absl::Time received, Effects& effects)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    ++frames_received_;
    last_frame_at_ = received;
    serving::SessionMetrics& metrics = service_.metrics_.ForSessions();
    Frame frame;
    frame.timestamp_ns = in.timestamp_ns();
    frame.received = received;
    frame.deadline = received + frame_deadline_;
    absl::StatusOr<scene::TrackedFrame> tracked =
        TrackedFrameOf(in, "frame", &frame.response_frame);
    absl::StatusOr<scene::FrameApplied> applied =
        tracked.ok() ? tracks_->Apply(*tracked) : tracked.status();
    absl::Status status = applied.status();
    if (status.ok()) {
      for (const std::string& track_id : applied->restarted_track_ids) {
        modes_.Forget(track_id);
        restarted_track_ids_.push_back(track_id);
      }
      metrics.OnTrackRestarts(static_cast<int>(applied->restarted_track_ids.size()));
      status = CheckBytesLocked();
      if (!status.ok()) {
        EndLocked(status);
        return;
      }
      frame.scene = scene_;
      frame.scene.agents = tracks_->Agents();
      // A frame without a forecastable agent now (e.g. the focal track absent) is refused alone.
      status = scene::ValidateScene(frame.scene, "frame", service_.limits_);
    }
    frame.tracks_s = Seconds(absl::Now() - received);
    if (!status.ok()) {
      metrics.OnFrames(serving::SessionFrameResult::kRefused);
      v1::FrameAnswer* answer = PushAnswerLocked()->mutable_frame();
      answer->set_timestamp_ns(frame.timestamp_ns);
      ToProto(status, answer->mutable_status());
      return;
    }
    metrics.OnStage(serving::SessionStage::kTracks, frame.tracks_s);
    metrics.OnTracks(tracks_->live_tracks());
    frame.slot = slots_.emplace(slots_.end());
    if (!forecasting_) {
      forecasting_ = true;
      forecasting_slot_ = frame.slot;
      ++outstanding_;
      effects.submit = std::move(frame);
      return;
    }
    if (waiting_) {
      // The newer frame replaces the waiting one: its observations are in, its forecast is not.
      metrics.OnFrames(serving::SessionFrameResult::kSkipped);
      frame.skipped_before = waiting_->skipped_before + 1;
      slots_.erase(waiting_->slot);
    }
    waiting_ = std::move(frame);
  }

  // Bytes held by the session against sessions.max_session_mb, also kept in the gauge.
  absl::Status CheckBytesLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    const int64_t bytes = pinned_bytes_ + tracks_->ApproximateBytes() + modes_.ApproximateBytes();
    service_.metrics_.ForSessions().AddBytes(bytes - accounted_bytes_);
    accounted_bytes_ = bytes;
    const int64_t limit = int64_t{service_.options_.max_session_mb} << 20;
    if (bytes <= limit) return absl::OkStatus();
    return MakeError(
        absl::StatusCode::kResourceExhausted, ErrorReason::kSessionLimit,
        absl::StrCat("the session holds ", bytes >> 20, " MB (map, histories, modes), ",
                     "over sessions.max_session_mb ", service_.options_.max_session_mb));
  }

  void Submit(Frame frame) {
    const absl::Time deadline = frame.deadline;
    std::vector<scene::SceneInput> scenes;
    scenes.push_back(std::move(frame.scene));
    auto pending = std::make_shared<Frame>(std::move(frame));
    const uint64_t submission = submissions_.fetch_add(1) + 1;
    Enter();  // left at the end of OnForecast
    const serving::DynamicBatcher::Ticket ticket = service_.batcher_.Submit(
        std::move(scenes), deadline,
        [this, pending](absl::StatusOr<std::vector<scene::SceneForecast>> result) {
          OnForecast(std::move(*pending), std::move(result));
        },
        // The planner waits for this frame's answer whatever the estimate says: late, it is
        // still its newest forecast (counted late); dropped only if the deadline passes first.
        serving::LateWork::kRun);
    bool cancel = false;
    {
      hivt::MutexLock lock(&mu_);
      if (forecasting_ && answered_submissions_ < submission) {
        ticket_ = ticket;
        cancel = transport_broken_;
      }
    }
    if (cancel && ticket != serving::DynamicBatcher::kNoTicket) service_.batcher_.Cancel(ticket);
  }

  // On a batcher thread, once per submitted frame.
  void OnForecast(Frame frame, absl::StatusOr<std::vector<scene::SceneForecast>> result) {
    Effects effects;
    {
      hivt::MutexLock lock(&mu_);
      if (transport_broken_) {
        slots_.erase(frame.slot);  // nobody to answer
      } else {
        try {
          AnswerLocked(frame, std::move(result));
        } catch (const std::exception& e) {
          frame.slot->Clear();
          v1::FrameAnswer* answer = frame.slot->mutable_frame();
          answer->set_timestamp_ns(frame.timestamp_ns);
          ToProto(InternalFromException("building the answer", e), answer->mutable_status());
        }
      }
      ++answered_submissions_;
      ticket_ = serving::DynamicBatcher::kNoTicket;
      forecasting_ = false;
      --outstanding_;
      // A waiting frame left while ending is a half-closed session's last: it is answered too.
      if (waiting_) {
        forecasting_ = true;
        forecasting_slot_ = waiting_->slot;
        ++outstanding_;
        effects.submit = std::move(*waiting_);
        waiting_.reset();
      }
      NextLocked(effects);
    }
    Run(std::move(effects));
    Leave();
  }

  void AnswerLocked(Frame& frame, absl::StatusOr<std::vector<scene::SceneForecast>> result)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    serving::SessionMetrics& metrics = service_.metrics_.ForSessions();
    const absl::Time answer_start = absl::Now();
    v1::FrameAnswer* answer = frame.slot->mutable_frame();
    answer->set_timestamp_ns(frame.timestamp_ns);
    answer->set_skipped_frames(frame.skipped_before);
    for (std::string& track_id : restarted_track_ids_) {
      answer->add_restarted_track_ids(std::move(track_id));
    }
    restarted_track_ids_.clear();
    absl::Status status = result.status();
    if (status.ok() && result->size() != 1) {
      status = MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                         absl::StrCat(result->size(), " forecasts for one frame"));
    }
    if (!status.ok()) {
      metrics.OnFrames(status.code() == absl::StatusCode::kDeadlineExceeded
                           ? serving::SessionFrameResult::kDeadlineExceeded
                           : serving::SessionFrameResult::kRefused);
      ToProto(status, answer->mutable_status());
      return;
    }
    scene::SceneForecast& forecast = result->front();
    answer->set_modes_restarted(!modes_.Assign(frame.timestamp_ns, forecast.agents));
    forecast.timings.validate_s = frame.tracks_s;
    status = ToProto(forecast, frame.response_frame, answer->mutable_forecast());
    if (!status.ok()) {
      answer->clear_forecast();
      ToProto(status, answer->mutable_status());
      metrics.OnFrames(serving::SessionFrameResult::kRefused);
      return;
    }
    const absl::Time now = absl::Now();
    answer->mutable_forecast()->mutable_timings()->set_total_seconds(Seconds(now - frame.received));
    metrics.OnStage(serving::SessionStage::kFeatures,
                    forecast.timings.map_lookup_s + forecast.timings.preprocess_s);
    metrics.OnStage(serving::SessionStage::kQueue, forecast.timings.queue_s);
    metrics.OnStage(serving::SessionStage::kForward, forecast.timings.model_s);
    metrics.OnStage(serving::SessionStage::kDecode, forecast.timings.postprocess_s);
    metrics.OnStage(serving::SessionStage::kAnswer, Seconds(now - answer_start));
    metrics.OnFrameDuration(Seconds(now - frame.received));
    metrics.OnFrames(now > frame.deadline ? serving::SessionFrameResult::kLate
                                          : serving::SessionFrameResult::kForecast);
  }

  // An answer at the end of the answer order, ready to be written (open, refusal).
  v1::SessionResponse* PushAnswerLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return &*slots_.emplace(slots_.end());
  }

  // The session is to end with `status` once what it owes is answered. The first reason wins.
  // `drop_waiting`: the waiting frame is not forecast (a half-close keeps it: the caller waits
  // for its last frame's answer).
  void EndLocked(const absl::Status& status, bool drop_waiting = true)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (!ending_) {
      ending_ = true;
      end_status_ = status;
      if (!status.ok()) {
        spdlog::debug("session_ending id={} status={}", session_id_, CapMessage(status.ToString()));
      }
    }
    if (drop_waiting && waiting_) {
      slots_.erase(waiting_->slot);
      waiting_.reset();
    }
    if (timer_armed_ && service_.cpu_.Cancel(idle_timer_)) {
      timer_armed_ = false;
      --outstanding_;
      LeaveStillVisited();
    }
  }

  // Moves ready answers (in order) to the writer, keeps one read outstanding while the session
  // goes on and its answers are read, and finishes once nothing is outstanding.
  void NextLocked(Effects& effects) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (transport_broken_) {
      // Nothing more is delivered: drop every answer but the one being written and the slot of
      // the frame being forecast, which their callbacks still use.
      for (auto it = slots_.begin(); it != slots_.end();) {
        it = forecasting_ && it == forecasting_slot_ ? std::next(it) : slots_.erase(it);
      }
      writes_.erase(writes_.begin() + (writing_ ? 1 : 0), writes_.end());
    }
    while (!transport_broken_ && !slots_.empty() && SlotReady(slots_.front())) {
      writes_.push_back(std::move(slots_.front()));
      slots_.pop_front();
    }
    if (!writing_ && !writes_.empty()) {
      writing_ = true;
      effects.write = &writes_.front();
    }
    if (opened_ && !ending_ && !reading_ && !reads_done_ && writes_.size() < kMaxQueuedAnswers) {
      reading_ = true;
      effects.read = true;
    }
    const bool owes_nothing = outstanding_ == 0 && !forecasting_ && !waiting_ && !writing_ &&
                              writes_.empty() && slots_.empty();
    if (ending_ && owes_nothing && !finished_) {
      finished_ = true;
      effects.finish = ToGrpcStatus(end_status_);
    }
  }

  // The answer of the frame being forecast is not ready until its forecast is back; every other
  // slot is ready once made.
  bool SlotReady(const v1::SessionResponse& slot) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return slot.kind_case() != v1::SessionResponse::KIND_NOT_SET;
  }

  void ArmIdleTimerLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    timer_armed_ = true;
    ++outstanding_;
    Enter();  // left when the timer has run, or once cancelled
    idle_timer_ = service_.cpu_.ScheduleAt(last_frame_at_ + service_.options_.idle_timeout,
                                           [this] { OnIdleTimer(); });
  }

  void OnIdleTimer() {
    Effects effects;
    {
      hivt::MutexLock lock(&mu_);
      // Armed until now: a timer EndLocked could not cancel (it had started) ends here.
      timer_armed_ = false;
      --outstanding_;
      if (!ending_) {
        if (absl::Now() - last_frame_at_ >= service_.options_.idle_timeout) {
          EndLocked(MakeError(
              absl::StatusCode::kUnavailable, ErrorReason::kSessionIdle,
              absl::StrCat("no frame for ", absl::FormatDuration(service_.options_.idle_timeout),
                           " (sessions.idle_timeout_s); reconnect with replay")));
        } else {
          ArmIdleTimerLocked();
        }
      }
      NextLocked(effects);
    }
    Run(std::move(effects));
    Leave();
  }

  SessionService& service_;
  grpc::CallbackServerContext* const context_;
  bool admitted_ = false;       // set in Start, read in OnDone
  std::atomic<int> visits_{1};  // gRPC's, until OnDone, and each task's (Enter, Leave)
  absl::Status end_status_;     // what the stream ends with

  hivt::Mutex mu_;
  v1::SessionRequest request_;  // the read buffer: one read at a time
  bool open_started_ ABSL_GUARDED_BY(mu_) = false;
  bool opened_ ABSL_GUARDED_BY(mu_) = false;
  std::string session_id_;
  scene::SceneInput scene_ ABSL_GUARDED_BY(mu_);  // the open's settings and pinned map
  // The frame the session's states come in and its core frame, settled at the open.
  ResponseFrame session_frame_ ABSL_GUARDED_BY(mu_);
  absl::Duration frame_deadline_ ABSL_GUARDED_BY(mu_);
  int64_t pinned_bytes_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t accounted_bytes_ = 0;  // in the bytes gauge; read in OnDone
  std::optional<scene::TrackHistories> tracks_ ABSL_GUARDED_BY(mu_);
  scene::ModeIdTracker modes_ ABSL_GUARDED_BY(mu_);
  std::vector<std::string> restarted_track_ids_ ABSL_GUARDED_BY(mu_);  // for the next answer
  int64_t frames_received_ ABSL_GUARDED_BY(mu_) = 0;

  bool forecasting_ ABSL_GUARDED_BY(mu_) = false;  // a frame is with the batcher
  std::optional<Frame> waiting_ ABSL_GUARDED_BY(mu_);
  serving::DynamicBatcher::Ticket ticket_ ABSL_GUARDED_BY(mu_) = serving::DynamicBatcher::kNoTicket;
  std::atomic<uint64_t> submissions_{0};
  std::list<v1::SessionResponse>::iterator forecasting_slot_ ABSL_GUARDED_BY(mu_);
  uint64_t answered_submissions_ ABSL_GUARDED_BY(mu_) = 0;

  // Answers in frame order: a forecast frame's slot is empty until its forecast is back.
  std::list<v1::SessionResponse> slots_ ABSL_GUARDED_BY(mu_);
  std::deque<v1::SessionResponse> writes_ ABSL_GUARDED_BY(mu_);  // front is being written
  bool writing_ ABSL_GUARDED_BY(mu_) = false;
  bool reading_ ABSL_GUARDED_BY(mu_) = true;  // Start's read
  bool reads_done_ ABSL_GUARDED_BY(mu_) = false;
  bool transport_broken_ ABSL_GUARDED_BY(mu_) = false;

  absl::Time last_frame_at_ ABSL_GUARDED_BY(mu_);
  bool timer_armed_ ABSL_GUARDED_BY(mu_) = false;
  serving::Scheduler::TaskId idle_timer_ ABSL_GUARDED_BY(mu_) = 0;
  // The open's task, a forecast, the idle timer and drain tasks not yet run: the session must
  // not finish (and be deleted) before they are.
  int outstanding_ ABSL_GUARDED_BY(mu_) = 0;
  bool ending_ ABSL_GUARDED_BY(mu_) = false;
  bool finished_ ABSL_GUARDED_BY(mu_) = false;
};

SessionService::SessionService(const SessionOptions& options, serving::DynamicBatcher& batcher,
                               map::HdMapStore* hd_maps, serving::Scheduler& cpu,
                               const scene::ValidationLimits& limits, serving::Metrics& metrics,
                               map::RegionDirectory* regions)
    : options_(options),
      batcher_(batcher),
      hd_maps_(hd_maps),
      cpu_(cpu),
      limits_(limits),
      metrics_(metrics),
      regions_(regions) {}

SessionService::~SessionService() = default;

grpc::ServerBidiReactor<v1::SessionRequest, v1::SessionResponse>* SessionService::Open(
    grpc::CallbackServerContext* context) {
  auto* session = new Session(*this, context);
  session->Start();
  return session;
}

bool SessionService::Admit(Session* session, absl::Status* refusal) {
  hivt::MutexLock lock(&mu_);
  if (draining_) {
    *refusal = MakeError(absl::StatusCode::kUnavailable, ErrorReason::kShuttingDown,
                         "the server is draining; open the session elsewhere");
    return false;
  }
  if (static_cast<int>(sessions_.size()) >= options_.max_sessions) {
    *refusal = MakeError(absl::StatusCode::kResourceExhausted, ErrorReason::kSessionLimit,
                         absl::StrCat(sessions_.size(), " sessions are open, the limit ",
                                      "(sessions.max_sessions)"));
    return false;
  }
  sessions_.insert(session);
  metrics_.ForSessions().OnOpened();
  return true;
}

void SessionService::Release(Session* session) {
  hivt::MutexLock lock(&mu_);
  if (sessions_.erase(session) > 0) metrics_.ForSessions().OnClosed();
}

void SessionService::BeginDrain() {
  hivt::MutexLock lock(&mu_);
  if (draining_) return;
  draining_ = true;
  for (Session* session : sessions_) session->BeginDrain();
}

int SessionService::ActiveSessions() const {
  hivt::MutexLock lock(&mu_);
  return static_cast<int>(sessions_.size());
}

}  // namespace hivt::service
