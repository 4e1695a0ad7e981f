// Metrics: every Prometheus series the server exports, resolved once at start (Family::Add
// locks and looks up). Names and labels: docs/metrics.md.
#pragma once

#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>

#include "common/error_reason.h"
#include "map/region_cache.h"
#include "scene/scene_input.h"
#include "serving/dynamic_batcher.h"

namespace prometheus {
class Counter;
class Gauge;
class Histogram;
class Registry;
template <typename T>
class Family;
}  // namespace prometheus

namespace hivt::serving {

// The RPC methods we count, a fixed label set.
enum class Method { kPredict, kGetModelInfo, kListRegions, kLoadRegion };
inline constexpr int kNumMethods = 4;

enum class Stage { kValidate, kMapLookup, kPreprocess, kQueue, kModel, kPostprocess };
inline constexpr int kNumStages = 6;

// The map a Predict was answered with (its scenes' map_source_used; "mixed" when they differ,
// "unknown" when it failed); other methods use kNone.
enum class MapSourceLabel { kHd, kOsm, kNone, kMixed, kUnknown };
inline constexpr int kNumMapSourceLabels = 5;
MapSourceLabel MapSourceLabelOf(const std::vector<scene::SceneForecast>& forecasts);

// The batch metrics of one model on one device, children resolved once. Thread-safe.
class BatcherMetrics final : public BatchObserver {
 public:
  void OnQueueDepth(int scenes, int agents) override;
  void OnQueueWait(absl::Duration wait) override;
  void OnBatch(int scenes, int agents, absl::Duration model_time) override;
  void OnRejected(Rejection reason) override;

 private:
  friend class Metrics;
  BatcherMetrics() = default;
  prometheus::Gauge* queued_scenes_ = nullptr;
  prometheus::Gauge* queued_agents_ = nullptr;
  prometheus::Histogram* queue_wait_ = nullptr;
  prometheus::Histogram* batch_scenes_ = nullptr;
  prometheus::Histogram* batch_agents_ = nullptr;
  prometheus::Histogram* batch_duration_ = nullptr;
  std::array<prometheus::Counter*, kNumRejections> rejections_{};
};

// The OSM region cache's metrics, per city (AV2 codes), children resolved once. Thread-safe.
class RegionMetrics final : public map::RegionCacheObserver {
 public:
  void OnLookup(const std::string& city_code, bool hit) override;
  void OnLoaded(const std::string& city_code, const absl::Status& status, double seconds) override;
  void OnEvicted(const std::string& city_code) override;
  void OnResidentBytes(int64_t bytes) override;

 private:
  friend class Metrics;
  struct City {
    prometheus::Counter* hits = nullptr;
    prometheus::Counter* misses = nullptr;
    prometheus::Counter* loads_ok = nullptr;
    prometheus::Counter* loads_failed = nullptr;
    prometheus::Counter* evictions = nullptr;
    prometheus::Histogram* load_seconds = nullptr;
  };
  RegionMetrics() = default;
  City* Find(const std::string& city_code);
  std::map<std::string, City> cities_;  // filled at construction, read-only after
  prometheus::Gauge* resident_bytes_ = nullptr;
};

// Thread-safe (prometheus-cpp metrics are atomic).
class Metrics {
 public:
  explicit Metrics(prometheus::Registry& registry);
  ~Metrics();

  // The batch metrics for one model and device; call once per batcher, at start. The result
  // lives as long as this Metrics.
  BatcherMetrics& ForBatcher(const std::string& model, const std::string& device);

  void RecordRequest(Method method, const absl::Status& status, double duration_s,
                     MapSourceLabel map_source = MapSourceLabel::kNone);
  void RecordPredictScenes(int scenes);
  void RecordSceneAgents(int agents);
  void RecordStages(const scene::StageTimings& timings);
  // Lane segments the model saw for one scene, by the map it used.
  void RecordSceneLanes(scene::MapSource map_source, int lane_segments);

  // The OSM region cache's observer; lives as long as this Metrics.
  RegionMetrics& ForRegions() { return *regions_; }

 private:
  void BuildRegionMetrics(prometheus::Registry& registry);

  static constexpr int kNumCodes = 17;  // grpc::StatusCode 0-16
  static constexpr int kNumReasons = 12;
  std::array<std::array<prometheus::Counter*, kNumCodes>, kNumMethods> requests_{};
  std::array<prometheus::Counter*, kNumReasons> failures_{};
  std::array<prometheus::Histogram*, kNumMethods> request_duration_{};
  std::array<prometheus::Histogram*, kNumMapSourceLabels> predict_duration_{};
  std::array<prometheus::Histogram*, kNumStages> stage_duration_{};
  prometheus::Histogram* scenes_per_request_ = nullptr;
  prometheus::Histogram* agents_per_scene_ = nullptr;
  std::array<prometheus::Histogram*, kNumMapSourceLabels> lanes_per_scene_{};
  std::unique_ptr<RegionMetrics> regions_;
  prometheus::Family<prometheus::Gauge>* queued_scenes_ = nullptr;
  prometheus::Family<prometheus::Gauge>* queued_agents_ = nullptr;
  prometheus::Family<prometheus::Histogram>* queue_wait_ = nullptr;
  prometheus::Family<prometheus::Histogram>* batch_scenes_ = nullptr;
  prometheus::Family<prometheus::Histogram>* batch_agents_ = nullptr;
  prometheus::Family<prometheus::Histogram>* batch_duration_ = nullptr;
  prometheus::Family<prometheus::Counter>* rejections_ = nullptr;
  std::vector<std::unique_ptr<BatcherMetrics>> batchers_;
};

absl::string_view MethodName(Method method);

}  // namespace hivt::serving
