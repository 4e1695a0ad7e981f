#include "service/services.h"

#include <atomic>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>
#include <google/protobuf/arena.h>
#include <spdlog/spdlog.h>

#include "common/error_reason.h"
#include "service/grpc_status.h"
#include "service/proto_convert.h"

namespace hivt::service {
namespace {

// The trailing-metadata key of the retry hint sent with RESOURCE_EXHAUSTED (milliseconds).
constexpr char kRetryAfterKey[] = "retry-after-ms";

// Finishes `reactor` with `status` and records the call.
grpc::ServerUnaryReactor* FinishWith(
    grpc::ServerUnaryReactor* reactor, serving::Metrics& metrics, serving::Method method,
    absl::Time started, const absl::Status& status,
    serving::MapSourceLabel map_source = serving::MapSourceLabel::kNone) {
  metrics.RecordRequest(method, status, absl::ToDoubleSeconds(absl::Now() - started), map_source);
  if (!status.ok()) {
    spdlog::debug("request_failed method={} status={}", std::string(serving::MethodName(method)),
                  status.ToString());
  }
  reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

}  // namespace

// One Predict call. Cancellation reaches the batcher through OnCancel; gRPC deletes nothing of
// ours, so the reactor deletes itself in OnDone, the last reaction.
class PredictionServiceImpl::PredictReactor final : public grpc::ServerUnaryReactor {
 public:
  PredictReactor(PredictionServiceImpl& service, grpc::CallbackServerContext* context,
                 v1::PredictResponse* response)
      : service_(service), context_(context), response_(response) {}

  void Start(const v1::PredictRequest& request) {
    const absl::Time started = absl::Now();
    absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(request, &frames_);
    absl::Status valid =
        scenes.ok() ? scene::ValidateScenes(*scenes, service_.limits_) : scenes.status();
    serving::Metrics& metrics = service_.metrics_;
    if (!valid.ok()) {
      FinishWith(this, metrics, serving::Method::kPredict, started, valid,
                 serving::MapSourceLabel::kUnknown);
      return;
    }
    metrics.RecordPredictScenes(static_cast<int>(scenes->size()));
    for (const scene::SceneInput& input : *scenes) {
      metrics.RecordSceneAgents(static_cast<int>(input.agents.size()));
    }
    const double validate_s = absl::ToDoubleSeconds(absl::Now() - started);
    ticket_ = service_.batcher_.Submit(
        *std::move(scenes), absl::FromChrono(context_->deadline()),
        [this, started, validate_s](absl::StatusOr<std::vector<scene::SceneForecast>> result) {
          Answer(started, validate_s, std::move(result));
        });
  }

  void OnCancel() override { service_.batcher_.Cancel(ticket_.load()); }
  void OnDone() override { delete this; }

 private:
  void Answer(absl::Time started, double validate_s,
              absl::StatusOr<std::vector<scene::SceneForecast>> result) {
    serving::Metrics& metrics = service_.metrics_;
    serving::MapSourceLabel map_source = serving::MapSourceLabel::kUnknown;
    absl::Status status = result.status();
    if (status.ok() && result->size() != frames_.size()) {
      status =
          MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                    absl::StrCat(result->size(), " forecasts for ", frames_.size(), " scenes"));
    }
    if (status.ok()) {
      map_source = serving::MapSourceLabelOf(*result);
      response_->set_model_name(service_.model_.name);
      response_->set_model_version(service_.model_.version);
      response_->set_model_trained(service_.model_.trained);
      const double total_s = absl::ToDoubleSeconds(absl::Now() - started);
      for (size_t i = 0; i < result->size() && status.ok(); ++i) {
        scene::SceneForecast& forecast = (*result)[i];
        forecast.timings.validate_s = validate_s;
        forecast.timings.total_s = total_s;
        metrics.RecordStages(forecast.timings);
        metrics.RecordSceneLanes(forecast.map_source_used, forecast.lane_segments);
        // In the scene's own frame (a WGS84 scene: through this thread's CityFrame).
        status = ToProto(forecast, frames_[i], response_->add_scenes());
      }
    } else if (std::optional<absl::Duration> retry = serving::RetryAfterOf(status)) {
      context_->AddTrailingMetadata(kRetryAfterKey,
                                    std::to_string(absl::ToInt64Milliseconds(*retry)));
    }
    FinishWith(this, metrics, serving::Method::kPredict, started, status, map_source);
  }

  PredictionServiceImpl& service_;
  grpc::CallbackServerContext* context_;
  v1::PredictResponse* response_;
  // Each scene's frame, for its answer; written in Start, read in Answer.
  std::vector<ResponseFrame> frames_;
  // Set before the reactor is returned to gRPC, read by OnCancel on a gRPC thread.
  std::atomic<serving::DynamicBatcher::Ticket> ticket_{serving::DynamicBatcher::kNoTicket};
};

PredictionServiceImpl::PredictionServiceImpl(serving::DynamicBatcher& batcher,
                                             const serving::PredictorInfo& model,
                                             const scene::ValidationLimits& limits,
                                             serving::Metrics& metrics)
    : batcher_(batcher), model_(model), limits_(limits), metrics_(metrics) {
  SetMessageAllocatorFor_Predict(&arena_allocator_);
}

namespace {

class ArenaMessages final : public grpc::MessageHolder<v1::PredictRequest, v1::PredictResponse> {
 public:
  ArenaMessages() : arena_(ArenaOptions()) {
    set_request(google::protobuf::Arena::CreateMessage<v1::PredictRequest>(&arena_));
    set_response(google::protobuf::Arena::CreateMessage<v1::PredictResponse>(&arena_));
  }
  void Release() override { delete this; }

 private:
  // Blocks of 64 KiB to start with: a real scene's request is tens to hundreds of KiB.
  static google::protobuf::ArenaOptions ArenaOptions() {
    google::protobuf::ArenaOptions options;
    options.start_block_size = 64 << 10;
    options.max_block_size = 1 << 20;
    return options;
  }
  google::protobuf::Arena arena_;
};

}  // namespace

grpc::MessageHolder<v1::PredictRequest, v1::PredictResponse>*
PredictionServiceImpl::ArenaAllocator::AllocateMessages() {
  return new ArenaMessages();
}

grpc::ServerUnaryReactor* PredictionServiceImpl::Predict(grpc::CallbackServerContext* context,
                                                         const v1::PredictRequest* request,
                                                         v1::PredictResponse* response) {
  auto* reactor = new PredictReactor(*this, context, response);
  reactor->Start(*request);
  return reactor;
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
                               serving::Metrics& metrics)
    : regions_(regions), loads_(loads), metrics_(metrics) {}

grpc::ServerUnaryReactor* MapServiceImpl::ListRegions(grpc::CallbackServerContext* context,
                                                      const v1::ListRegionsRequest*,
                                                      v1::ListRegionsResponse* response) {
  const absl::Time started = absl::Now();
  if (regions_ != nullptr) {
    for (const map::RegionStatus& status : regions_->List()) {
      ToProto(status, response->add_regions());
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
  absl::StatusOr<scene::City> city = CityFromProto(request->city(), "city");
  if (!city.ok()) {
    return FinishWith(reactor, metrics_, serving::Method::kLoadRegion, started, city.status());
  }
  const std::string code(scene::CityCode(*city));
  if (regions_ == nullptr) {
    return FinishWith(reactor, metrics_, serving::Method::kLoadRegion, started,
                      MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                                absl::StrCat("city: no OSM region is configured for ", code)));
  }
  // A load reads and indexes a whole OSM file: seconds, off the gRPC threads.
  loads_.Schedule([this, reactor, response, started, code] {
    const absl::Status loaded = regions_->Load(code);
    absl::Status status = loaded;
    if (loaded.code() != absl::StatusCode::kNotFound) {
      // The region's state answers, READY or FAILED with the reason.
      status = absl::OkStatus();
      for (const map::RegionStatus& region : regions_->List()) {
        if (region.city_code == code) ToProto(region, response);
      }
    }
    FinishWith(reactor, metrics_, serving::Method::kLoadRegion, started, status);
  });
  return reactor;
}

std::string RegionHealth::ServiceName(const std::string& city_code) {
  return absl::StrCat("hivt.v1.map/", city_code);
}

void RegionHealth::Attach(grpc::HealthCheckServiceInterface* health,
                          const std::vector<std::string>& configured) {
  hivt::MutexLock lock(&mu_);
  health_ = health;
  for (const std::string& code : configured) SetLocked(code, ready_[code]);
}

void RegionHealth::SetLocked(const std::string& city_code, bool ready) {
  ready_[city_code] = ready;
  if (health_ != nullptr) health_->SetServingStatus(ServiceName(city_code), ready);
}

void RegionHealth::OnLookup(const std::string& city_code, bool hit) {
  metrics_.OnLookup(city_code, hit);
}

void RegionHealth::OnLoaded(const std::string& city_code, const absl::Status& status,
                            double seconds) {
  metrics_.OnLoaded(city_code, status, seconds);
  hivt::MutexLock lock(&mu_);
  // A failed reload keeps serving the version already loaded.
  SetLocked(city_code, status.ok() || ready_[city_code]);
}

void RegionHealth::OnEvicted(const std::string& city_code) {
  metrics_.OnEvicted(city_code);
  hivt::MutexLock lock(&mu_);
  SetLocked(city_code, false);
}

void RegionHealth::OnResidentBytes(int64_t bytes) { metrics_.OnResidentBytes(bytes); }

}  // namespace hivt::service
