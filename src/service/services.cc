#include "service/services.h"

#include <atomic>
#include <chrono>
#include <exception>
#include <optional>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>
#include <google/protobuf/arena.h>
#include <grpcpp/support/proto_buffer_writer.h>
#include <spdlog/spdlog.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "service/grpc_status.h"
#include "service/proto_convert.h"
#include "serving/constant_velocity_predictor.h"

namespace hivt::service {
namespace {

// The trailing-metadata key of the retry hint sent with RESOURCE_EXHAUSTED (milliseconds).
constexpr char kRetryAfterKey[] = "retry-after-ms";

// The region all `frames` were served in; nullopt when they differ or one has none.
std::optional<std::string> SharedRegion(const std::vector<ResponseFrame>& frames) {
  if (frames.empty() || frames.front().region.empty()) return std::nullopt;
  for (const ResponseFrame& frame : frames) {
    if (frame.region != frames.front().region) return std::nullopt;
  }
  return frames.front().region;
}

// LoadRegion's region: `name`, else the AV2 code of `city`; both given must agree.
absl::StatusOr<std::string> RegionNameOf(const v1::LoadRegionRequest& request) {
  if (request.city() == v1::CITY_UNSPECIFIED) {
    if (request.name().empty()) {
      return InvalidArgument(ErrorReason::kInvalidRequest, "name",
                             "required: a region of ListRegions (or its city)");
    }
    return request.name();
  }
  HIVT_ASSIGN_OR_RETURN(scene::City city, CityFromProto(request.city(), "city"));
  const std::string code(scene::CityCode(city));
  if (!request.name().empty() && request.name() != code) {
    return InvalidArgument(ErrorReason::kInvalidRequest, "name",
                           absl::StrCat("\"", request.name(), "\" is not the region of city ", code,
                                        "; give one of the two"));
  }
  return code;
}

void LogFailure(serving::Method method, const absl::Status& status) {
  if (!status.ok()) {
    spdlog::debug("request_failed method={} status={}", std::string(serving::MethodName(method)),
                  CapMessage(status.ToString()));
  }
}

// Finishes `reactor` with `status` and records the call.
grpc::ServerUnaryReactor* FinishWith(
    grpc::ServerUnaryReactor* reactor, serving::Metrics& metrics, serving::Method method,
    absl::Time started, const absl::Status& status,
    serving::MapSourceLabel map_source = serving::MapSourceLabel::kNone) {
  metrics.RecordRequest(method, status, absl::ToDoubleSeconds(absl::Now() - started), map_source);
  LogFailure(method, status);
  reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

// Each call's request, and then its response, on a protobuf arena: a request is thousands of
// small agent-state messages and a response thousands of trajectory points. Blocks of 64 KiB
// to start with: a real scene's request is tens to hundreds of KiB.
google::protobuf::ArenaOptions CallArenaOptions() {
  google::protobuf::ArenaOptions options;
  options.start_block_size = 64 << 10;
  options.max_block_size = 1 << 20;
  return options;
}

// Whether the call's deadline has passed (within the slack of gRPC's deadline timer).
bool DeadlinePassed(const grpc::CallbackServerContext& context) {
  return std::chrono::system_clock::now() + std::chrono::milliseconds(10) >= context.deadline();
}

absl::Status InternalFromException(absl::string_view stage, const std::exception& e) {
  return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                   absl::StrCat(stage, " failed: ", e.what()));
}

absl::Status DeadlineExpired() {
  return MakeError(absl::StatusCode::kDeadlineExceeded, ErrorReason::kDeadlineExceeded,
                   "the call's deadline passed before its answer");
}

// The model a response names (docs/api.md section 8): the one chosen for scenes[0]'s map source,
// which is the default model when scenes[0] fell back to the baseline because its model failed;
// trained only when every scene's model is.
scene::ModelRef ResponseModel(const std::vector<scene::SceneForecast>& forecasts,
                              const serving::PredictorInfo& default_model) {
  scene::ModelRef chosen{default_model.name, default_model.version, default_model.trained};
  const scene::SceneForecast& first = forecasts.front();
  const bool baseline_for_failure = first.fallback &&
                                    default_model.kind != serving::kConstantVelocityKind &&
                                    first.model.name == serving::kConstantVelocityName;
  if (!first.model.name.empty() && !baseline_for_failure) {
    chosen.name = first.model.name;
    chosen.version = first.model.version;
  }
  chosen.trained = true;
  for (const scene::SceneForecast& forecast : forecasts) {
    chosen.trained = chosen.trained &&
                     (forecast.model.name.empty() ? default_model.trained : forecast.model.trained);
  }
  return chosen;
}

}  // namespace

// One Predict call. Cancellation reaches the batcher through OnCancel; gRPC deletes nothing of
// ours, so the reactor deletes itself in OnDone, the last reaction, after counting the call.
class PredictionServiceImpl::PredictReactor final : public grpc::ServerUnaryReactor {
 public:
  PredictReactor(PredictionServiceImpl& service, grpc::CallbackServerContext* context,
                 grpc::ByteBuffer* response)
      : service_(service), context_(context), response_(response), started_(absl::Now()) {}

  void Start(const grpc::ByteBuffer& request) {
    absl::StatusOr<AdmittedRequest> admitted = Admit(request);
    if (!admitted.ok()) {
      Complete(admitted.status(), serving::MapSourceLabel::kUnknown);
      return;
    }
    serving::Metrics& metrics = service_.metrics_;
    metrics.RecordPredictScenes(static_cast<int>(admitted->scenes.size()));
    for (const scene::SceneInput& input : admitted->scenes) {
      metrics.RecordSceneAgents(static_cast<int>(input.agents.size()));
    }
    for (const ResponseFrame& frame : admitted->frames) {
      metrics.RecordRegionResolution(frame.resolution);
    }
    frames_ = std::move(admitted->frames);
    const double validate_s = absl::ToDoubleSeconds(absl::Now() - started_);
    ticket_ = service_.batcher_.Submit(
        std::move(admitted->scenes), absl::FromChrono(context_->deadline()),
        [this, validate_s](absl::StatusOr<std::vector<scene::SceneForecast>> result) {
          Answer(validate_s, std::move(result));
        });
  }

  void OnCancel() override {
    // gRPC cancels a call whose deadline passes as it cancels one its client gave up on.
    if (DeadlinePassed(*context_)) deadline_expired_ = true;
    service_.batcher_.Cancel(ticket_.load());
  }

  void OnDone() override {
    absl::Status status = status_;
    // The status the caller got: an answer the transport did not deliver (the client went, or
    // its deadline passed first) is no answer.
    if (context_->IsCancelled() && (status.ok() || status.code() == absl::StatusCode::kCancelled)) {
      if (deadline_expired_ || DeadlinePassed(*context_)) {
        status = DeadlineExpired();
      } else if (status.ok()) {
        status = absl::CancelledError("the call ended before its answer was delivered");
      }
    }
    service_.metrics_.RecordRequest(serving::Method::kPredict, status, answered_s_, map_source_);
    delete this;
  }

 private:
  // Decodes, checks and converts the request; the message and its arena are gone on return
  // (queued scenes hold their own copies).
  // On a gRPC callback thread: an exception (allocation) becomes this call's INTERNAL.
  absl::StatusOr<AdmittedRequest> Admit(const grpc::ByteBuffer& bytes) {
    try {
      google::protobuf::Arena arena(CallArenaOptions());
      auto* request = google::protobuf::Arena::CreateMessage<v1::PredictRequest>(&arena);
      if (absl::Status parsed = ParsePredictRequest(bytes, request); !parsed.ok()) return parsed;
      return AdmitPredictRequest(*request, service_.admission_, service_.regions_);
    } catch (const std::exception& e) {
      return InternalFromException("admitting the request", e);
    }
  }

  // An exception here (allocation, frame conversion) must still finish the call, or it would
  // hang until its deadline and never be counted.
  void Answer(double validate_s, absl::StatusOr<std::vector<scene::SceneForecast>> result) {
    try {
      BuildAnswer(validate_s, std::move(result));
    } catch (const std::exception& e) {
      Complete(InternalFromException("building the answer", e), serving::MapSourceLabel::kUnknown);
    }
  }

  void BuildAnswer(double validate_s, absl::StatusOr<std::vector<scene::SceneForecast>> result) {
    serving::Metrics& metrics = service_.metrics_;
    serving::MapSourceLabel map_source = serving::MapSourceLabel::kUnknown;
    absl::Status status = result.status();
    if (status.code() == absl::StatusCode::kCancelled && deadline_expired_) {
      status = DeadlineExpired();
    }
    if (status.ok() && result->size() != frames_.size()) {
      status =
          MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                    absl::StrCat(result->size(), " forecasts for ", frames_.size(), " scenes"));
    }
    if (status.ok()) {
      const absl::Time answer_start = absl::Now();
      map_source = serving::MapSourceLabelOf(*result);
      google::protobuf::Arena arena(CallArenaOptions());
      auto* response = google::protobuf::Arena::CreateMessage<v1::PredictResponse>(&arena);
      const scene::ModelRef chosen = ResponseModel(*result, service_.model_);
      response->set_model_name(chosen.name);
      response->set_model_version(chosen.version);
      response->set_model_trained(chosen.trained);
      const double total_s = absl::ToDoubleSeconds(absl::Now() - started_);
      for (size_t i = 0; i < result->size() && status.ok(); ++i) {
        scene::SceneForecast& forecast = (*result)[i];
        forecast.timings.validate_s = validate_s;
        forecast.timings.total_s = total_s;
        metrics.RecordStages(forecast.timings);
        metrics.RecordSceneLanes(forecast.map_source_used, forecast.lane_segments);
        // In the scene's own frame (a WGS84 scene: through this thread's CityFrame).
        status = ToProto(forecast, frames_[i], response->add_scenes());
      }
      // The estimate at admission is an upper bound; this is the exact size, so gRPC never
      // fails the send for it.
      if (status.ok()) {
        status = CheckResponseBytes(static_cast<int64_t>(response->ByteSizeLong()),
                                    service_.admission_.max_message_bytes, false);
      }
      if (status.ok()) {
        if (std::optional<std::string> region = SharedRegion(frames_)) {
          context_->AddTrailingMetadata(kRegionMetadataKey, *region);
        }
        bool own_buffer = false;
        const grpc::Status encoded = grpc::SerializationTraits<v1::PredictResponse>::Serialize(
            *response, response_, &own_buffer);
        if (!encoded.ok()) {
          status = MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                             absl::StrCat("encoding the answer: ", encoded.error_message()));
        }
      }
      metrics.RecordStage(serving::Stage::kAnswer,
                          absl::ToDoubleSeconds(absl::Now() - answer_start));
    } else if (std::optional<absl::Duration> retry = serving::RetryAfterOf(status)) {
      context_->AddTrailingMetadata(kRetryAfterKey,
                                    std::to_string(absl::ToInt64Milliseconds(*retry)));
    }
    Complete(status, map_source);
  }

  // Answers the call; OnDone counts it.
  void Complete(const absl::Status& status, serving::MapSourceLabel map_source) {
    status_ = status;
    map_source_ = map_source;
    answered_s_ = absl::ToDoubleSeconds(absl::Now() - started_);
    LogFailure(serving::Method::kPredict, status);
    Finish(ToGrpcStatus(status));
  }

  PredictionServiceImpl& service_;
  grpc::CallbackServerContext* context_;
  grpc::ByteBuffer* response_;
  const absl::Time started_;
  // Each scene's frame, for its answer; written in Start, read in Answer.
  std::vector<ResponseFrame> frames_;
  // Set before the reactor is returned to gRPC, read by OnCancel on a gRPC thread.
  std::atomic<serving::DynamicBatcher::Ticket> ticket_{serving::DynamicBatcher::kNoTicket};
  // Set by OnCancel when the call's deadline had passed.
  std::atomic<bool> deadline_expired_{false};
  // What the call was answered with; written before Finish, read in OnDone.
  absl::Status status_;
  serving::MapSourceLabel map_source_ = serving::MapSourceLabel::kUnknown;
  double answered_s_ = 0.0;
};

PredictionServiceImpl::PredictionServiceImpl(serving::DynamicBatcher& batcher,
                                             const serving::PredictorInfo& model,
                                             const scene::ValidationLimits& limits,
                                             serving::Metrics& metrics, int64_t max_message_bytes,
                                             SessionService* sessions,
                                             map::RegionDirectory* regions)
    : sessions_(sessions),
      regions_(regions),
      batcher_(batcher),
      model_(model),
      admission_{limits, max_message_bytes, {model.name, model.version}},
      metrics_(metrics) {}

grpc::ServerUnaryReactor* PredictionServiceImpl::Predict(grpc::CallbackServerContext* context,
                                                         const grpc::ByteBuffer* request,
                                                         grpc::ByteBuffer* response) {
  auto* reactor = new PredictReactor(*this, context, response);
  reactor->Start(*request);
  return reactor;
}

grpc::ServerBidiReactor<v1::SessionRequest, v1::SessionResponse>*
PredictionServiceImpl::StreamForecasts(grpc::CallbackServerContext* context) {
  if (sessions_ != nullptr) return sessions_->Open(context);
  // The generated default answers UNIMPLEMENTED.
  return v1::PredictionService::WithCallbackMethod_StreamForecasts<
      v1::PredictionService::Service>::StreamForecasts(context);
}

ModelServiceImpl::ModelServiceImpl(std::vector<const serving::PredictorInfo*> models,
                                   serving::Metrics& metrics)
    : models_(std::move(models)), metrics_(metrics) {}

grpc::ServerUnaryReactor* ModelServiceImpl::GetModelInfo(grpc::CallbackServerContext* context,
                                                         const v1::GetModelInfoRequest*,
                                                         v1::GetModelInfoResponse* response) {
  const absl::Time started = absl::Now();
  for (size_t i = 0; i < models_.size(); ++i) ToProto(*models_[i], i == 0, response->add_models());
  return FinishWith(context->DefaultReactor(), metrics_, serving::Method::kGetModelInfo, started,
                    absl::OkStatus());
}

MapServiceImpl::MapServiceImpl(map::RegionCache* regions, serving::Scheduler& loads,
                               serving::Metrics& metrics, map::RegionCache* lanelet2_maps)
    : regions_(regions), loads_(loads), metrics_(metrics), lanelet2_maps_(lanelet2_maps) {}

grpc::ServerUnaryReactor* MapServiceImpl::ListRegions(grpc::CallbackServerContext* context,
                                                      const v1::ListRegionsRequest*,
                                                      v1::ListRegionsResponse* response) {
  const absl::Time started = absl::Now();
  if (regions_ != nullptr) {
    for (const map::RegionStatus& status : regions_->List()) {
      ToProto(status, v1::MAP_SOURCE_OSM, response->add_regions());
    }
  }
  if (lanelet2_maps_ != nullptr) {
    for (const map::RegionStatus& status : lanelet2_maps_->List()) {
      ToProto(status, v1::MAP_SOURCE_LANELET2, response->add_regions());
    }
  }
  return FinishWith(context->DefaultReactor(), metrics_, serving::Method::kListRegions, started,
                    absl::OkStatus());
}

grpc::ServerUnaryReactor* MapServiceImpl::LoadRegion(grpc::CallbackServerContext* context,
                                                     const v1::LoadRegionRequest* request,
                                                     v1::Region* response) {
  const absl::Time started = absl::Now();
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  absl::StatusOr<std::string> name = RegionNameOf(*request);
  if (!name.ok()) {
    return FinishWith(reactor, metrics_, serving::Method::kLoadRegion, started, name.status());
  }
  const std::string code = *std::move(name);
  const bool lanelet2 = request->source() == v1::MAP_SOURCE_LANELET2;
  if (!lanelet2 && request->source() != v1::MAP_SOURCE_UNSPECIFIED &&
      request->source() != v1::MAP_SOURCE_OSM) {
    return FinishWith(reactor, metrics_, serving::Method::kLoadRegion, started,
                      InvalidArgument(ErrorReason::kInvalidRequest, "source",
                                      "OSM (or unspecified) for a region, LANELET2 for a "
                                      "preloaded Lanelet2 map"));
  }
  map::RegionCache* const cache = lanelet2 ? lanelet2_maps_ : regions_;
  if (cache == nullptr || (lanelet2 && request->city() != v1::CITY_UNSPECIFIED)) {
    return FinishWith(reactor, metrics_, serving::Method::kLoadRegion, started,
                      MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                                absl::StrCat("name: no ", lanelet2 ? "Lanelet2 map" : "OSM region",
                                             " is configured named ", code)));
  }
  // A load reads and indexes a whole map file: up to seconds, off the gRPC threads.
  loads_.Schedule([this, reactor, response, started, code, cache, lanelet2] {
    const absl::Status loaded = cache->Load(code);
    absl::Status status = loaded;
    if (loaded.code() != absl::StatusCode::kNotFound) {
      // The region's state answers, READY or FAILED with the reason.
      status = absl::OkStatus();
      for (const map::RegionStatus& region : cache->List()) {
        if (region.name == code) {
          ToProto(region, lanelet2 ? v1::MAP_SOURCE_LANELET2 : v1::MAP_SOURCE_OSM, response);
        }
      }
    }
    FinishWith(reactor, metrics_, serving::Method::kLoadRegion, started, status);
  });
  return reactor;
}

std::vector<std::string> RegionHealth::ServiceNames(const std::string& name,
                                                    const std::string& source) {
  std::vector<std::string> names = {absl::StrCat("hivt.v1.map/", source, "/", name)};
  // The name of v1's first release, kept for the six AV2 regions.
  if (source == "osm" && scene::CityFromCodeOrName(name)) {
    names.push_back(absl::StrCat("hivt.v1.map/", name));
  }
  return names;
}

void RegionHealth::Attach(grpc::HealthCheckServiceInterface* health,
                          const std::vector<std::string>& configured) {
  hivt::MutexLock lock(&mu_);
  health_ = health;
  for (const std::string& code : configured) SetLocked(code, ready_[code]);
}

void RegionHealth::SetLocked(const std::string& name, bool ready) {
  ready_[name] = ready;
  if (health_ == nullptr) return;
  for (const std::string& service : ServiceNames(name, source_)) {
    health_->SetServingStatus(service, ready);
  }
}

void RegionHealth::OnLookup(const std::string& name, bool hit) { metrics_.OnLookup(name, hit); }

void RegionHealth::OnLoaded(const std::string& name, const absl::Status& status, double seconds) {
  metrics_.OnLoaded(name, status, seconds);
  hivt::MutexLock lock(&mu_);
  // A failed reload keeps serving the version already loaded.
  SetLocked(name, status.ok() || ready_[name]);
}

void RegionHealth::OnEvicted(const std::string& name) {
  metrics_.OnEvicted(name);
  hivt::MutexLock lock(&mu_);
  SetLocked(name, false);
}

void RegionHealth::OnResidentBytes(int64_t bytes) { metrics_.OnResidentBytes(bytes); }

}  // namespace hivt::service
