// The hivt.v1 gRPC services. They hold references to the core, translate, delegate and finish;
// no callback thread ever blocks on a model.
#pragma once

#include <vector>

#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/validation.h"
#include "serving/dynamic_batcher.h"
#include "serving/metrics.h"
#include "serving/predictor.h"

namespace hivt::service {

// Thread-safe; stateless beyond its collaborators. A client's cancellation takes its queued
// scenes out of the batcher; RESOURCE_EXHAUSTED carries `retry-after-ms` in trailing metadata.
class PredictionServiceImpl final : public v1::PredictionService::CallbackService {
 public:
  PredictionServiceImpl(serving::DynamicBatcher& batcher, const serving::PredictorInfo& model,
                        const scene::ValidationLimits& limits, serving::Metrics& metrics);

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* context,
                                    const v1::PredictRequest* request,
                                    v1::PredictResponse* response) override;

 private:
  class PredictReactor;
  serving::DynamicBatcher& batcher_;
  const serving::PredictorInfo& model_;
  const scene::ValidationLimits limits_;
  serving::Metrics& metrics_;
};

// Lists the served models; the first is the default. Thread-safe.
class ModelServiceImpl final : public v1::ModelService::CallbackService {
 public:
  ModelServiceImpl(std::vector<const serving::PredictorInfo*> models, serving::Metrics& metrics);

  grpc::ServerUnaryReactor* GetModelInfo(grpc::CallbackServerContext* context,
                                         const v1::GetModelInfoRequest* request,
                                         v1::GetModelInfoResponse* response) override;

 private:
  std::vector<const serving::PredictorInfo*> models_;
  serving::Metrics& metrics_;
};

// Reports the configured map regions (none are configured in this build). Thread-safe.
class MapServiceImpl final : public v1::MapService::CallbackService {
 public:
  explicit MapServiceImpl(serving::Metrics& metrics);

  grpc::ServerUnaryReactor* ListRegions(grpc::CallbackServerContext* context,
                                        const v1::ListRegionsRequest* request,
                                        v1::ListRegionsResponse* response) override;

 private:
  serving::Metrics& metrics_;
};

}  // namespace hivt::service
