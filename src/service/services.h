// The hivt.v1 gRPC services. They hold references to the core, translate, delegate and finish;
// no callback thread ever blocks on a model.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/support/message_allocator.h>

#include "common/mutex.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "map/region_cache.h"
#include "scene/validation.h"
#include "serving/dynamic_batcher.h"
#include "serving/metrics.h"
#include "serving/predictor.h"
#include "serving/scheduler.h"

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
  // Each call's request and response on one protobuf arena: a request is thousands of small
  // agent-state messages and a response thousands of trajectory points.
  class ArenaAllocator final
      : public grpc::MessageAllocator<v1::PredictRequest, v1::PredictResponse> {
   public:
    grpc::MessageHolder<v1::PredictRequest, v1::PredictResponse>* AllocateMessages() override;
  };
  ArenaAllocator arena_allocator_;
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

// Reports and loads the OSM regions of the server's region cache. LoadRegion waits for the
// load on `loads` (never on a gRPC thread). `regions` may be null (no regions configured).
// Thread-safe.
class MapServiceImpl final : public v1::MapService::CallbackService {
 public:
  MapServiceImpl(map::RegionCache* regions, serving::Scheduler& loads, serving::Metrics& metrics);

  grpc::ServerUnaryReactor* ListRegions(grpc::CallbackServerContext* context,
                                        const v1::ListRegionsRequest* request,
                                        v1::ListRegionsResponse* response) override;
  grpc::ServerUnaryReactor* LoadRegion(grpc::CallbackServerContext* context,
                                       const v1::LoadRegionRequest* request,
                                       v1::Region* response) override;

 private:
  map::RegionCache* const regions_;
  serving::Scheduler& loads_;
  serving::Metrics& metrics_;
};

// Forwards the region cache's reports to its metrics and keeps one grpc.health.v1 service per
// configured city, "hivt.v1.map/<city code>": SERVING while a version of the region is ready.
// Thread-safe.
class RegionHealth final : public map::RegionCacheObserver {
 public:
  explicit RegionHealth(map::RegionCacheObserver& metrics) : metrics_(metrics) {}

  // Publishes to `health` from now on, starting with the current state of every city in
  // `configured` (by code; NOT_SERVING until a load succeeds).
  void Attach(grpc::HealthCheckServiceInterface* health,
              const std::vector<std::string>& configured);

  void OnLookup(const std::string& city_code, bool hit) override;
  void OnLoaded(const std::string& city_code, const absl::Status& status, double seconds) override;
  void OnEvicted(const std::string& city_code) override;
  void OnResidentBytes(int64_t bytes) override;

  static std::string ServiceName(const std::string& city_code);

 private:
  void SetLocked(const std::string& city_code, bool ready) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  map::RegionCacheObserver& metrics_;
  hivt::Mutex mu_;
  grpc::HealthCheckServiceInterface* health_ ABSL_GUARDED_BY(mu_) = nullptr;
  std::map<std::string, bool> ready_ ABSL_GUARDED_BY(mu_);
};

}  // namespace hivt::service
