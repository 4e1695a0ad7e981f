// Metrics: every Prometheus series the server exports, resolved once at start (Family::Add
// locks and looks up). Names and labels: docs/metrics.md.
#pragma once

#include <array>
#include <map>
#include <string>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>

#include "common/error_reason.h"
#include "scene/scene_input.h"

namespace prometheus {
class Counter;
class Histogram;
class Registry;
}  // namespace prometheus

namespace hivt::serving {

// The RPC methods we count, a fixed label set.
enum class Method { kPredict, kGetModelInfo, kListRegions };
inline constexpr int kNumMethods = 3;

enum class Stage { kValidate, kMapLookup, kPreprocess, kQueue, kModel, kPostprocess };
inline constexpr int kNumStages = 6;

// Thread-safe (prometheus-cpp metrics are atomic).
class Metrics {
 public:
  explicit Metrics(prometheus::Registry& registry);

  void RecordRequest(Method method, const absl::Status& status, double duration_s);
  void RecordPredictScenes(int scenes);
  void RecordSceneAgents(int agents);
  void RecordStages(const scene::StageTimings& timings);

 private:
  static constexpr int kNumCodes = 17;  // grpc::StatusCode 0-16
  static constexpr int kNumReasons = 12;
  std::array<std::array<prometheus::Counter*, kNumCodes>, kNumMethods> requests_{};
  std::array<prometheus::Counter*, kNumReasons> failures_{};
  std::array<prometheus::Histogram*, kNumMethods> request_duration_{};
  std::array<prometheus::Histogram*, kNumStages> stage_duration_{};
  prometheus::Histogram* scenes_per_request_ = nullptr;
  prometheus::Histogram* agents_per_scene_ = nullptr;
};

absl::string_view MethodName(Method method);

}  // namespace hivt::serving
