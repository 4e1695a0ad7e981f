// The hivt.v1 gRPC services. They hold references to the core, translate, delegate and finish;
// no callback thread ever blocks on a model.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/support/byte_buffer.h>

#include "common/mutex.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "map/region_cache.h"
#include "scene/validation.h"
#include "service/predict_admission.h"
#include "service/session_service.h"
#include "serving/dynamic_batcher.h"
#include "serving/metrics.h"
#include "serving/predictor.h"
#include "serving/scheduler.h"

namespace hivt::service {

// Thread-safe; stateless beyond its collaborators. A client's cancellation takes its queued
// scenes out of the batcher; RESOURCE_EXHAUSTED carries `retry-after-ms` in trailing metadata.
//
// Predict is a raw method: the service decodes the request bytes itself (onto a per-call
// arena), so bytes that are no PredictRequest are answered INVALID_ARGUMENT and counted like
// any other bad request, and it encodes the answer itself, so an answer over
// `max_message_bytes` (refused up front from an estimate, checked again exactly) is never
// handed to gRPC. Every call is counted once, when it is done, with the status the caller got:
// an answer the transport could not deliver is counted CANCELLED, or DEADLINE_EXCEEDED when
// the caller's deadline had passed.
//
// StreamForecasts is a session of `sessions` (service/session_service.h); without one it is
// UNIMPLEMENTED.
class PredictionServiceImpl final : public v1::PredictionService::WithRawCallbackMethod_Predict<
                                        v1::PredictionService::WithCallbackMethod_StreamForecasts<
                                            v1::PredictionService::Service>> {
 public:
  PredictionServiceImpl(serving::DynamicBatcher& batcher, const serving::PredictorInfo& model,
                        const scene::ValidationLimits& limits, serving::Metrics& metrics,
                        int64_t max_message_bytes, SessionService* sessions = nullptr,
                        map::RegionDirectory* regions = nullptr);

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* context,
                                    const grpc::ByteBuffer* request,
                                    grpc::ByteBuffer* response) override;

  grpc::ServerBidiReactor<v1::SessionRequest, v1::SessionResponse>* StreamForecasts(
      grpc::CallbackServerContext* context) override;

 private:
  class PredictReactor;
  SessionService* const sessions_;
  map::RegionDirectory* const regions_;  // null: no regions configured
  serving::DynamicBatcher& batcher_;
  const serving::PredictorInfo& model_;
  const AdmissionLimits admission_;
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

// Reports and loads the OSM regions of the server's region cache and its preloaded Lanelet2 maps
// (source MAP_SOURCE_LANELET2). LoadRegion waits for the load on `loads` (never on a gRPC
// thread). `regions` and `lanelet2_maps` may be null (none configured). Thread-safe.
class MapServiceImpl final : public v1::MapService::CallbackService {
 public:
  MapServiceImpl(map::RegionCache* regions, serving::Scheduler& loads, serving::Metrics& metrics,
                 map::RegionCache* lanelet2_maps = nullptr);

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
  map::RegionCache* const lanelet2_maps_;
};

// Forwards a region cache's reports to its metrics and keeps one grpc.health.v1 service per
// configured region, "hivt.v1.map/<source>/<name>" (source "osm", or "lanelet2" for the cache of
// preloaded Lanelet2 maps): SERVING while a version of the region is ready (and, for the six AV2
// OSM regions, "hivt.v1.map/<code>" as before). Thread-safe.
class RegionHealth final : public map::RegionCacheObserver {
 public:
  explicit RegionHealth(map::RegionCacheObserver& metrics, std::string source = "osm")
      : metrics_(metrics), source_(std::move(source)) {}

  // Publishes to `health` from now on, starting with the current state of every region in
  // `configured` (by name; NOT_SERVING until a load succeeds).
  void Attach(grpc::HealthCheckServiceInterface* health,
              const std::vector<std::string>& configured);

  void OnLookup(const std::string& name, bool hit) override;
  void OnLoaded(const std::string& name, const absl::Status& status, double seconds) override;
  void OnEvicted(const std::string& name) override;
  void OnResidentBytes(int64_t bytes) override;

  // The health service names of region `name` of `source`.
  static std::vector<std::string> ServiceNames(const std::string& name,
                                               const std::string& source = "osm");

 private:
  void SetLocked(const std::string& name, bool ready) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  map::RegionCacheObserver& metrics_;
  const std::string source_;
  hivt::Mutex mu_;
  grpc::HealthCheckServiceInterface* health_ ABSL_GUARDED_BY(mu_) = nullptr;
  std::map<std::string, bool> ready_ ABSL_GUARDED_BY(mu_);
};

}  // namespace hivt::service
