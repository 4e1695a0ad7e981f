#include "serving/metrics.h"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

namespace hivt::serving {
namespace {

// Buckets, defined once: latency from 0.5 ms to 10 s; sizes in powers of two.
const prometheus::Histogram::BucketBoundaries kLatencyBuckets = {
    0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0};
const prometheus::Histogram::BucketBoundaries kCountBuckets = {1,  2,   4,   8,   16,  32,
                                                               64, 128, 256, 512, 1024};

constexpr const char* kCodeNames[] = {
    "OK",        "CANCELLED",      "UNKNOWN",           "INVALID_ARGUMENT",   "DEADLINE_EXCEEDED",
    "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
    "ABORTED",   "OUT_OF_RANGE",   "UNIMPLEMENTED",     "INTERNAL",           "UNAVAILABLE",
    "DATA_LOSS", "UNAUTHENTICATED"};

constexpr const char* kStageNames[kNumStages] = {"validate", "map",     "features",
                                                 "queue",    "forward", "decode"};

}  // namespace

absl::string_view MethodName(Method method) {
  switch (method) {
    case Method::kPredict:
      return "Predict";
    case Method::kGetModelInfo:
      return "GetModelInfo";
    case Method::kListRegions:
      return "ListRegions";
  }
  return "unknown";
}

Metrics::Metrics(prometheus::Registry& registry) {
  auto& requests = prometheus::BuildCounter()
                       .Name("hivt_requests_total")
                       .Help("RPCs answered, by method and gRPC status code")
                       .Register(registry);
  auto& failures = prometheus::BuildCounter()
                       .Name("hivt_request_failures_total")
                       .Help("Failed RPCs by stable error reason")
                       .Register(registry);
  auto& duration = prometheus::BuildHistogram()
                       .Name("hivt_request_duration_seconds")
                       .Help("RPC latency inside the server, by method")
                       .Register(registry);
  auto& stages = prometheus::BuildHistogram()
                     .Name("hivt_stage_duration_seconds")
                     .Help("Per-scene time spent in each stage of a Predict")
                     .Register(registry);
  for (int m = 0; m < kNumMethods; ++m) {
    const std::string method(MethodName(static_cast<Method>(m)));
    for (int c = 0; c < kNumCodes; ++c) {
      requests_[m][c] = &requests.Add({{"method", method}, {"code", kCodeNames[c]}});
    }
    request_duration_[m] = &duration.Add({{"method", method}}, kLatencyBuckets);
  }
  for (int r = 0; r < kNumReasons; ++r) {
    failures_[r] =
        &failures.Add({{"reason", std::string(ErrorReasonName(static_cast<ErrorReason>(r)))}});
  }
  for (int s = 0; s < kNumStages; ++s) {
    stage_duration_[s] = &stages.Add({{"stage", kStageNames[s]}}, kLatencyBuckets);
  }
  scenes_per_request_ = &prometheus::BuildHistogram()
                             .Name("hivt_request_scenes")
                             .Help("Scenes per Predict request")
                             .Register(registry)
                             .Add({}, kCountBuckets);
  agents_per_scene_ = &prometheus::BuildHistogram()
                           .Name("hivt_scene_agents")
                           .Help("Agents per scene in Predict requests")
                           .Register(registry)
                           .Add({}, kCountBuckets);
}

void Metrics::RecordRequest(Method method, const absl::Status& status, double duration_s) {
  const int m = static_cast<int>(method);
  const int code = static_cast<int>(status.code());
  requests_[m][code >= 0 && code < kNumCodes ? code : 2]->Increment();
  request_duration_[m]->Observe(duration_s);
  if (!status.ok()) failures_[static_cast<int>(ReasonOf(status))]->Increment();
}

void Metrics::RecordPredictScenes(int scenes) { scenes_per_request_->Observe(scenes); }

void Metrics::RecordSceneAgents(int agents) { agents_per_scene_->Observe(agents); }

void Metrics::RecordStages(const scene::StageTimings& timings) {
  const double seconds[kNumStages] = {timings.validate_s,   timings.map_lookup_s,
                                      timings.preprocess_s, timings.queue_s,
                                      timings.model_s,      timings.postprocess_s};
  for (int s = 0; s < kNumStages; ++s) stage_duration_[s]->Observe(seconds[s]);
}

}  // namespace hivt::serving
