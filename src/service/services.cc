#include "service/services.h"

#include <spdlog/spdlog.h>

#include <absl/time/clock.h>

#include "service/grpc_status.h"
#include "service/proto_convert.h"

namespace hivt::service {
namespace {

// Finishes `reactor` with `status` and records the call.
grpc::ServerUnaryReactor* FinishWith(grpc::ServerUnaryReactor* reactor, serving::Metrics& metrics,
                                     serving::Method method, absl::Time started,
                                     const absl::Status& status) {
  metrics.RecordRequest(method, status, absl::ToDoubleSeconds(absl::Now() - started));
  if (!status.ok()) {
    spdlog::debug("request_failed method={} status={}", std::string(serving::MethodName(method)),
                  status.ToString());
  }
  reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

}  // namespace

PredictionServiceImpl::PredictionServiceImpl(serving::RequestExecutor& executor,
                                             const serving::PredictorInfo& model,
                                             const scene::ValidationLimits& limits,
                                             serving::Metrics& metrics)
    : executor_(executor), model_(model), limits_(limits), metrics_(metrics) {}

grpc::ServerUnaryReactor* PredictionServiceImpl::Predict(grpc::CallbackServerContext* context,
                                                         const v1::PredictRequest* request,
                                                         v1::PredictResponse* response) {
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  const absl::Time started = absl::Now();
  absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(*request);
  absl::Status valid = scenes.ok() ? scene::ValidateScenes(*scenes, limits_) : scenes.status();
  if (!valid.ok()) {
    return FinishWith(reactor, metrics_, serving::Method::kPredict, started, valid);
  }
  metrics_.RecordPredictScenes(static_cast<int>(scenes->size()));
  for (const scene::SceneInput& input : *scenes) {
    metrics_.RecordSceneAgents(static_cast<int>(input.agents.size()));
  }
  const double validate_s = absl::ToDoubleSeconds(absl::Now() - started);
  executor_.Submit(
      *std::move(scenes), absl::FromChrono(context->deadline()),
      [this, reactor, response, started,
       validate_s](absl::StatusOr<std::vector<scene::SceneForecast>> result) {
        if (result.ok()) {
          response->set_model_name(model_.name);
          response->set_model_version(model_.version);
          const double total_s = absl::ToDoubleSeconds(absl::Now() - started);
          for (scene::SceneForecast& forecast : *result) {
            forecast.timings.validate_s = validate_s;
            forecast.timings.total_s = total_s;
            metrics_.RecordStages(forecast.timings);
            ToProto(forecast, response->add_scenes());
          }
        }
        FinishWith(reactor, metrics_, serving::Method::kPredict, started, result.status());
      });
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

MapServiceImpl::MapServiceImpl(serving::Metrics& metrics) : metrics_(metrics) {}

grpc::ServerUnaryReactor* MapServiceImpl::ListRegions(grpc::CallbackServerContext* context,
                                                      const v1::ListRegionsRequest*,
                                                      v1::ListRegionsResponse*) {
  return FinishWith(context->DefaultReactor(), metrics_, serving::Method::kListRegions,
                    absl::Now(), absl::OkStatus());
}

}  // namespace hivt::service
