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
#include "serving/map_resolver.h"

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
enum class Method { kPredict, kGetModelInfo, kListRegions, kLoadRegion, kStreamForecasts };
inline constexpr int kNumMethods = 5;

// kAnswer: building and serialising the answer (Predict only; sessions have their own stages).
enum class Stage { kValidate, kMapLookup, kPreprocess, kQueue, kModel, kPostprocess, kAnswer };
inline constexpr int kNumStages = 7;

// What became of a session frame (hivt_session_frames_total{result}).
enum class SessionFrameResult { kForecast, kSkipped, kRefused, kDeadlineExceeded, kLate };
inline constexpr int kNumSessionFrameResults = 5;
// Where a session frame's time goes, receipt to answer (hivt_session_stage_duration_seconds).
enum class SessionStage { kTracks, kFeatures, kQueue, kForward, kDecode, kAnswer };
inline constexpr int kNumSessionStages = 6;

// The map a Predict was answered with (its scenes' map_source_used; "mixed" when they differ,
// "unknown" when it failed); other methods use kNone.
enum class MapSourceLabel { kHd, kOsm, kNone, kMixed, kUnknown, kLanelet2 };
inline constexpr int kNumMapSourceLabels = 6;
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

// How a scene's region was settled at the service edge (hivt_scene_region_resolutions_total).
enum class RegionResolution {
  kCity,       // its AV2 city
  kNamed,      // the region it names
  kContained,  // the smallest region holding its reference agent (a session: its frame's origin)
  kNone,       // no region holds it: a frame of its own, no OSM rung
};
inline constexpr int kNumRegionResolutions = 4;

// The OSM region cache's metrics, children resolved once: hivt_map_region_*{source="osm", region}
// for the regions named in AddRegions, and, for the six AV2 regions, the first release's
// hivt_osm_region_*{city} alongside. Thread-safe once AddRegions is done.
class RegionMetrics final : public map::RegionCacheObserver {
 public:
  // Makes the children of `names` (configured regions); call before the cache reports.
  void AddRegions(const std::vector<std::string>& names);

  void OnLookup(const std::string& name, bool hit) override;
  void OnLoaded(const std::string& name, const absl::Status& status, double seconds) override;
  void OnEvicted(const std::string& name) override;
  void OnResidentBytes(int64_t bytes) override;

 private:
  friend class Metrics;
  struct Children {
    prometheus::Counter* hits = nullptr;
    prometheus::Counter* misses = nullptr;
    prometheus::Counter* loads_ok = nullptr;
    prometheus::Counter* loads_failed = nullptr;
    prometheus::Counter* evictions = nullptr;
    prometheus::Histogram* load_seconds = nullptr;
  };
  // One metric family set: lookups, loads, evictions, load seconds.
  struct Families {
    prometheus::Family<prometheus::Counter>* lookups = nullptr;
    prometheus::Family<prometheus::Counter>* loads = nullptr;
    prometheus::Family<prometheus::Counter>* evictions = nullptr;
    prometheus::Family<prometheus::Histogram>* load_seconds = nullptr;
  };
  // The children of one region in `families`, labelled with the pair (key, value) and, unless
  // empty, `source`.
  static Children AddChildren(const Families& families, const char* key, const std::string& value,
                              const std::string& source);
  explicit RegionMetrics(std::string source) : source_(std::move(source)) {}
  const std::string source_;  // the label: "osm" or "lanelet2"
  const std::vector<Children>* Find(const std::string& name) const;
  Families by_region_;
  Families by_city_;
  std::map<std::string, std::vector<Children>> children_;  // by region name
  prometheus::Gauge* resident_bytes_ = nullptr;
  prometheus::Gauge* resident_bytes_by_source_ = nullptr;
};

// How inline HD and Lanelet2 maps and content ids were answered
// (hivt_inline_map_checks_total{map_source, result}). Thread-safe.
class InlineMapMetrics final : public InlineMapObserver {
 public:
  void OnInlineMapCheck(scene::MapSource source, InlineMapCheck result) override;

 private:
  friend class Metrics;
  InlineMapMetrics() = default;
  std::array<prometheus::Counter*, 3> hd_checks_{};  // by InlineMapCheck
  std::array<prometheus::Counter*, 3> lanelet2_checks_{};
};

// The planner sessions' metrics (StreamForecasts), children resolved once. Thread-safe.
class SessionMetrics {
 public:
  void OnOpened();
  void OnClosed();
  void OnFrames(SessionFrameResult result, int frames = 1);
  // Receipt of a forecast frame to its answer handed to gRPC.
  void OnFrameDuration(double seconds);
  void OnStage(SessionStage stage, double seconds);
  void OnTracks(int live_tracks);  // per forecast frame
  void OnTrackRestarts(int restarts);
  void AddBytes(int64_t delta);  // held by all sessions

 private:
  friend class Metrics;
  SessionMetrics() = default;
  prometheus::Gauge* active_ = nullptr;
  std::array<prometheus::Counter*, kNumSessionFrameResults> frames_{};
  prometheus::Histogram* frame_duration_ = nullptr;
  std::array<prometheus::Histogram*, kNumSessionStages> stages_{};
  prometheus::Histogram* tracks_ = nullptr;
  prometheus::Counter* track_restarts_ = nullptr;
  prometheus::Gauge* bytes_ = nullptr;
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
  // A stream's end (StreamForecasts): counted like a call, its lifetime not observed (a session
  // lasts hours; the latency buckets end at 10 s).
  void RecordStreamEnd(Method method, const absl::Status& status);
  void RecordPredictScenes(int scenes);
  void RecordSceneAgents(int agents);
  // The six stages of a scene's timings (not kAnswer).
  void RecordStages(const scene::StageTimings& timings);
  void RecordStage(Stage stage, double seconds);
  // Lane segments the model saw for one scene, by the map it used.
  void RecordSceneLanes(scene::MapSource map_source, int lane_segments);
  // How one scene (or a session, at its open) found the region it is served in.
  void RecordRegionResolution(RegionResolution resolution);

  // The OSM region cache's observer; lives as long as this Metrics.
  RegionMetrics& ForRegions() { return *regions_; }
  // The preloaded Lanelet2 maps' cache: hivt_map_region_*{source="lanelet2"}.
  RegionMetrics& ForLanelet2Maps() { return *lanelet2_maps_; }
  SessionMetrics& ForSessions() { return *sessions_; }
  InlineMapMetrics& ForInlineMaps() { return *inline_maps_; }

 private:
  void BuildRegionMetrics(prometheus::Registry& registry);
  void BuildSessionMetrics(prometheus::Registry& registry);

  static constexpr int kNumCodes = 17;  // grpc::StatusCode 0-16
  static constexpr int kNumReasons = kNumErrorReasons;
  std::array<std::array<prometheus::Counter*, kNumCodes>, kNumMethods> requests_{};
  std::array<prometheus::Counter*, kNumReasons> failures_{};
  std::array<prometheus::Histogram*, kNumMethods> request_duration_{};
  std::array<prometheus::Histogram*, kNumMapSourceLabels> predict_duration_{};
  std::array<prometheus::Histogram*, kNumStages> stage_duration_{};
  prometheus::Histogram* scenes_per_request_ = nullptr;
  prometheus::Histogram* agents_per_scene_ = nullptr;
  std::array<prometheus::Histogram*, kNumMapSourceLabels> lanes_per_scene_{};
  std::array<prometheus::Counter*, kNumRegionResolutions> region_resolutions_{};
  std::unique_ptr<RegionMetrics> regions_;
  std::unique_ptr<RegionMetrics> lanelet2_maps_;
  std::unique_ptr<SessionMetrics> sessions_;
  std::unique_ptr<InlineMapMetrics> inline_maps_;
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
