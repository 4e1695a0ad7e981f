#include "serving/metrics.h"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

namespace hivt::serving {
namespace {

// Buckets, defined once: latency from 0.5 ms to 10 s; sizes in powers of two.
const prometheus::Histogram::BucketBoundaries kLatencyBuckets = {
    0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0};
const prometheus::Histogram::BucketBoundaries kCountBuckets = {1,  2,   4,   8,   16,  32,
                                                               64, 128, 256, 512, 1024};
// Agents per batch reach tens of thousands (max_batch_agents).
const prometheus::Histogram::BucketBoundaries kAgentBuckets = {
    1, 4, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192, 16384, 32768, 65536};
// Queue waits and batch times start well below a millisecond.
const prometheus::Histogram::BucketBoundaries kShortLatencyBuckets = {
    0.00001, 0.00002, 0.00005, 0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005,
    0.01,    0.02,    0.05,    0.1,    0.2,    0.5,    1.0,   2.0,   5.0};

// Lane segments per scene: a 100-125 m receptive field holds tens to thousands.
const prometheus::Histogram::BucketBoundaries kLaneBuckets = {0,   16,  32,   64,   128,
                                                              256, 512, 1024, 2048, 4096};
// An OSM region loads in milliseconds (a neighbourhood) to minutes (a metro area).
const prometheus::Histogram::BucketBoundaries kLoadBuckets = {0.01, 0.05, 0.1, 0.5, 1,
                                                              5,    10,   30,  60,  300};

constexpr const char* kMapSourceNames[kNumMapSourceLabels] = {"hd",    "osm",     "none",
                                                              "mixed", "unknown", "lanelet2"};
constexpr const char* kRejectionNames[kNumRejections] = {"queue_full", "deadline_exceeded",
                                                         "cancelled", "shutting_down", "failed"};

constexpr const char* kCodeNames[] = {
    "OK",        "CANCELLED",      "UNKNOWN",           "INVALID_ARGUMENT",   "DEADLINE_EXCEEDED",
    "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION",
    "ABORTED",   "OUT_OF_RANGE",   "UNIMPLEMENTED",     "INTERNAL",           "UNAVAILABLE",
    "DATA_LOSS", "UNAUTHENTICATED"};

constexpr const char* kStageNames[kNumStages] = {"validate", "map",    "features", "queue",
                                                 "forward",  "decode", "answer"};
constexpr const char* kSessionFrameResultNames[kNumSessionFrameResults] = {
    "forecast", "skipped", "refused", "deadline_exceeded", "late"};
constexpr const char* kSessionStageNames[kNumSessionStages] = {"tracks",  "features", "queue",
                                                               "forward", "decode",   "answer"};

}  // namespace

absl::string_view MethodName(Method method) {
  switch (method) {
    case Method::kPredict:
      return "Predict";
    case Method::kGetModelInfo:
      return "GetModelInfo";
    case Method::kListRegions:
      return "ListRegions";
    case Method::kLoadRegion:
      return "LoadRegion";
    case Method::kStreamForecasts:
      return "StreamForecasts";
  }
  return "unknown";
}

MapSourceLabel MapSourceLabelOf(const std::vector<scene::SceneForecast>& forecasts) {
  if (forecasts.empty()) return MapSourceLabel::kNone;
  const scene::MapSource first = forecasts.front().map_source_used;
  for (const scene::SceneForecast& forecast : forecasts) {
    if (forecast.map_source_used != first) return MapSourceLabel::kMixed;
  }
  switch (first) {
    case scene::MapSource::kHd:
      return MapSourceLabel::kHd;
    case scene::MapSource::kOsm:
      return MapSourceLabel::kOsm;
    case scene::MapSource::kNone:
      return MapSourceLabel::kNone;
    case scene::MapSource::kLanelet2:
      return MapSourceLabel::kLanelet2;
    case scene::MapSource::kAuto:
      break;
  }
  return MapSourceLabel::kUnknown;
}

void BatcherMetrics::OnQueueDepth(int scenes, int agents) {
  queued_scenes_->Set(scenes);
  queued_agents_->Set(agents);
}

void BatcherMetrics::OnQueueWait(absl::Duration wait) {
  queue_wait_->Observe(absl::ToDoubleSeconds(wait));
}

void BatcherMetrics::OnBatch(int scenes, int agents, absl::Duration model_time) {
  batch_scenes_->Observe(scenes);
  batch_agents_->Observe(agents);
  batch_duration_->Observe(absl::ToDoubleSeconds(model_time));
}

void BatcherMetrics::OnRejected(Rejection reason) {
  rejections_[static_cast<int>(reason)]->Increment();
}

RegionMetrics::Children RegionMetrics::AddChildren(const Families& families, const char* key,
                                                   const std::string& value,
                                                   const std::string& source) {
  prometheus::Labels labels = {{key, value}};
  if (!source.empty()) labels["source"] = source;
  auto with = [&labels](const char* result) {
    prometheus::Labels more = labels;
    more["result"] = result;
    return more;
  };
  Children children;
  children.hits = &families.lookups->Add(with("hit"));
  children.misses = &families.lookups->Add(with("miss"));
  children.loads_ok = &families.loads->Add(with("ok"));
  children.loads_failed = &families.loads->Add(with("failed"));
  children.evictions = &families.evictions->Add(labels);
  children.load_seconds = &families.load_seconds->Add(labels, kLoadBuckets);
  return children;
}

void RegionMetrics::AddRegions(const std::vector<std::string>& names) {
  for (const std::string& name : names) {
    std::vector<Children>& children = children_[name];
    if (!children.empty()) continue;
    children.push_back(AddChildren(by_region_, "region", name, source_));
    // The first release's families name the OSM regions of the AV2 cities only.
    if (by_city_.lookups != nullptr && scene::CityFromCodeOrName(name)) {
      children.push_back(AddChildren(by_city_, "city", name, /*source=*/""));
    }
  }
}

const std::vector<RegionMetrics::Children>* RegionMetrics::Find(const std::string& name) const {
  auto found = children_.find(name);
  return found == children_.end() ? nullptr : &found->second;
}

void RegionMetrics::OnLookup(const std::string& name, bool hit) {
  if (const auto* found = Find(name)) {
    for (const Children& c : *found) (hit ? c.hits : c.misses)->Increment();
  }
}

void RegionMetrics::OnLoaded(const std::string& name, const absl::Status& status, double seconds) {
  const auto* found = Find(name);
  if (found == nullptr) return;
  for (const Children& c : *found) {
    (status.ok() ? c.loads_ok : c.loads_failed)->Increment();
    if (status.ok()) c.load_seconds->Observe(seconds);
  }
}

void RegionMetrics::OnEvicted(const std::string& name) {
  if (const auto* found = Find(name)) {
    for (const Children& c : *found) c.evictions->Increment();
  }
}

void RegionMetrics::OnResidentBytes(int64_t bytes) {
  if (resident_bytes_ != nullptr) resident_bytes_->Set(static_cast<double>(bytes));
  resident_bytes_by_source_->Set(static_cast<double>(bytes));
}

Metrics::~Metrics() = default;

BatcherMetrics& Metrics::ForBatcher(const std::string& model, const std::string& device) {
  const prometheus::Labels labels = {{"model", model}, {"device", device}};
  auto batcher = std::unique_ptr<BatcherMetrics>(new BatcherMetrics());
  batcher->queued_scenes_ = &queued_scenes_->Add(labels);
  batcher->queued_agents_ = &queued_agents_->Add(labels);
  batcher->queue_wait_ = &queue_wait_->Add(labels, kShortLatencyBuckets);
  batcher->batch_scenes_ = &batch_scenes_->Add(labels, kCountBuckets);
  batcher->batch_agents_ = &batch_agents_->Add(labels, kAgentBuckets);
  batcher->batch_duration_ = &batch_duration_->Add(labels, kShortLatencyBuckets);
  for (int r = 0; r < kNumRejections; ++r) {
    prometheus::Labels with_reason = labels;
    with_reason["reason"] = kRejectionNames[r];
    batcher->rejections_[r] = &rejections_->Add(with_reason);
  }
  batchers_.push_back(std::move(batcher));
  return *batchers_.back();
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
  auto& predict_duration = prometheus::BuildHistogram()
                               .Name("hivt_predict_duration_seconds")
                               .Help("Predict latency inside the server, by the map it used")
                               .Register(registry);
  for (int s = 0; s < kNumMapSourceLabels; ++s) {
    predict_duration_[s] =
        &predict_duration.Add({{"map_source", kMapSourceNames[s]}}, kLatencyBuckets);
  }
  queued_scenes_ = &prometheus::BuildGauge()
                        .Name("hivt_queued_scenes")
                        .Help("Prepared scenes waiting for a batch, by model and device")
                        .Register(registry);
  queued_agents_ = &prometheus::BuildGauge()
                        .Name("hivt_queued_agents")
                        .Help("Agents of the prepared scenes waiting for a batch")
                        .Register(registry);
  queue_wait_ = &prometheus::BuildHistogram()
                     .Name("hivt_queue_wait_seconds")
                     .Help("Per scene: time from prepared to the start of its batch")
                     .Register(registry);
  batch_scenes_ = &prometheus::BuildHistogram()
                       .Name("hivt_batch_scenes")
                       .Help("Scenes per model forward")
                       .Register(registry);
  batch_agents_ = &prometheus::BuildHistogram()
                       .Name("hivt_batch_agents")
                       .Help("Agents per model forward")
                       .Register(registry);
  batch_duration_ = &prometheus::BuildHistogram()
                         .Name("hivt_batch_duration_seconds")
                         .Help("Model time per batch (RunBatch: forward and decode)")
                         .Register(registry);
  rejections_ = &prometheus::BuildCounter()
                     .Name("hivt_batcher_rejections_total")
                     .Help("Requests the batcher answered without forecasts, by reason")
                     .Register(registry);
  auto& lanes = prometheus::BuildHistogram()
                    .Name("hivt_scene_lane_segments")
                    .Help("Lane segments within the receptive field per scene, by map used")
                    .Register(registry);
  for (int s = 0; s < kNumMapSourceLabels; ++s) {
    lanes_per_scene_[s] = &lanes.Add({{"map_source", kMapSourceNames[s]}}, kLaneBuckets);
  }
  auto& resolutions = prometheus::BuildCounter()
                          .Name("hivt_scene_region_resolutions_total")
                          .Help(
                              "How scenes found the region they are served in: city, named, "
                              "contained (found by position) or none")
                          .Register(registry);
  const char* const resolution_names[kNumRegionResolutions] = {"city", "named", "contained",
                                                               "none"};
  for (int r = 0; r < kNumRegionResolutions; ++r) {
    region_resolutions_[r] = &resolutions.Add({{"result", resolution_names[r]}});
  }
  BuildRegionMetrics(registry);
  BuildSessionMetrics(registry);
}

void Metrics::BuildSessionMetrics(prometheus::Registry& registry) {
  sessions_ = std::unique_ptr<SessionMetrics>(new SessionMetrics());
  sessions_->active_ = &prometheus::BuildGauge()
                            .Name("hivt_sessions_active")
                            .Help("Open planner sessions (StreamForecasts)")
                            .Register(registry)
                            .Add({});
  auto& frames = prometheus::BuildCounter()
                     .Name("hivt_session_frames_total")
                     .Help("Session frames by what became of them")
                     .Register(registry);
  for (int r = 0; r < kNumSessionFrameResults; ++r) {
    sessions_->frames_[r] = &frames.Add({{"result", kSessionFrameResultNames[r]}});
  }
  sessions_->frame_duration_ = &prometheus::BuildHistogram()
                                    .Name("hivt_session_frame_duration_seconds")
                                    .Help("Session frames: receipt to answer written")
                                    .Register(registry)
                                    .Add({}, kShortLatencyBuckets);
  auto& stages = prometheus::BuildHistogram()
                     .Name("hivt_session_stage_duration_seconds")
                     .Help("Session frames: time per stage, receipt to answer")
                     .Register(registry);
  for (int s = 0; s < kNumSessionStages; ++s) {
    sessions_->stages_[s] = &stages.Add({{"stage", kSessionStageNames[s]}}, kShortLatencyBuckets);
  }
  sessions_->tracks_ = &prometheus::BuildHistogram()
                            .Name("hivt_session_tracks")
                            .Help("Live tracks per forecast session frame")
                            .Register(registry)
                            .Add({}, kCountBuckets);
  sessions_->track_restarts_ = &prometheus::BuildCounter()
                                    .Name("hivt_session_track_restarts_total")
                                    .Help("Track histories restarted by a jump")
                                    .Register(registry)
                                    .Add({});
  auto& checks = prometheus::BuildCounter()
                     .Name("hivt_inline_map_checks_total")
                     .Help(
                         "Inline HD and Lanelet2 maps and content ids by how the store "
                         "answered them")
                     .Register(registry);
  inline_maps_ = std::unique_ptr<InlineMapMetrics>(new InlineMapMetrics());
  constexpr const char* kCheckNames[] = {"same", "parsed", "not_found"};
  for (int c = 0; c < 3; ++c) {
    inline_maps_->hd_checks_[c] = &checks.Add({{"map_source", "hd"}, {"result", kCheckNames[c]}});
    inline_maps_->lanelet2_checks_[c] =
        &checks.Add({{"map_source", "lanelet2"}, {"result", kCheckNames[c]}});
  }
  sessions_->bytes_ = &prometheus::BuildGauge()
                           .Name("hivt_session_bytes")
                           .Help("Memory held by all sessions (maps, histories, modes)")
                           .Register(registry)
                           .Add({});
}

void InlineMapMetrics::OnInlineMapCheck(scene::MapSource source, InlineMapCheck result) {
  (source == scene::MapSource::kLanelet2 ? lanelet2_checks_ : hd_checks_)[static_cast<int>(result)]
      ->Increment();
}

void SessionMetrics::OnOpened() { active_->Increment(); }
void SessionMetrics::OnClosed() { active_->Decrement(); }
void SessionMetrics::OnFrames(SessionFrameResult result, int frames) {
  frames_[static_cast<int>(result)]->Increment(frames);
}
void SessionMetrics::OnFrameDuration(double seconds) { frame_duration_->Observe(seconds); }
void SessionMetrics::OnStage(SessionStage stage, double seconds) {
  stages_[static_cast<int>(stage)]->Observe(seconds);
}
void SessionMetrics::OnTracks(int live_tracks) { tracks_->Observe(live_tracks); }
void SessionMetrics::OnTrackRestarts(int restarts) { track_restarts_->Increment(restarts); }
void SessionMetrics::AddBytes(int64_t delta) {
  if (delta >= 0) {
    bytes_->Increment(static_cast<double>(delta));
  } else {
    bytes_->Decrement(static_cast<double>(-delta));
  }
}

void Metrics::BuildRegionMetrics(prometheus::Registry& registry) {
  regions_ = std::unique_ptr<RegionMetrics>(new RegionMetrics("osm"));
  RegionMetrics::Families& by_region = regions_->by_region_;
  by_region.lookups = &prometheus::BuildCounter()
                           .Name("hivt_map_region_lookups_total")
                           .Help(
                               "Map region lookups by source, region and result (hit: a "
                               "version was ready)")
                           .Register(registry);
  by_region.loads = &prometheus::BuildCounter()
                         .Name("hivt_map_region_loads_total")
                         .Help("Map region loads and reloads by source, region and result")
                         .Register(registry);
  by_region.evictions = &prometheus::BuildCounter()
                             .Name("hivt_map_region_evictions_total")
                             .Help("Map regions evicted to stay within the memory budget")
                             .Register(registry);
  by_region.load_seconds = &prometheus::BuildHistogram()
                                .Name("hivt_map_region_load_seconds")
                                .Help("Time to read a region's file and build its lanes and index")
                                .Register(registry);
  RegionMetrics::Families& by_city = regions_->by_city_;
  by_city.lookups = &prometheus::BuildCounter()
                         .Name("hivt_osm_region_lookups_total")
                         .Help(
                             "OSM region lookups of the AV2 cities by city and result "
                             "(hivt_map_region_lookups_total has every region)")
                         .Register(registry);
  by_city.loads = &prometheus::BuildCounter()
                       .Name("hivt_osm_region_loads_total")
                       .Help("OSM region loads and reloads of the AV2 cities by city and result")
                       .Register(registry);
  by_city.evictions = &prometheus::BuildCounter()
                           .Name("hivt_osm_region_evictions_total")
                           .Help("OSM regions of the AV2 cities evicted, by city")
                           .Register(registry);
  by_city.load_seconds = &prometheus::BuildHistogram()
                              .Name("hivt_osm_region_load_seconds")
                              .Help("Time to read an AV2 city's OSM file and build its lanes")
                              .Register(registry);
  regions_->resident_bytes_ = &prometheus::BuildGauge()
                                   .Name("hivt_osm_region_resident_bytes")
                                   .Help("Memory held by the loaded OSM regions")
                                   .Register(registry)
                                   .Add({});
  auto& resident_by_source = prometheus::BuildGauge()
                                 .Name("hivt_map_region_resident_bytes")
                                 .Help("Memory held by the loaded map regions")
                                 .Register(registry);
  regions_->resident_bytes_by_source_ = &resident_by_source.Add({{"source", "osm"}});
  lanelet2_maps_ = std::unique_ptr<RegionMetrics>(new RegionMetrics("lanelet2"));
  lanelet2_maps_->by_region_ = by_region;
  lanelet2_maps_->resident_bytes_by_source_ = &resident_by_source.Add({{"source", "lanelet2"}});
  std::vector<std::string> av2;
  av2.reserve(scene::kNumCities);
  for (int c = 0; c < scene::kNumCities; ++c) {
    av2.emplace_back(scene::CityCode(static_cast<scene::City>(c)));
  }
  regions_->AddRegions(av2);
}

void Metrics::RecordRequest(Method method, const absl::Status& status, double duration_s,
                            MapSourceLabel map_source) {
  RecordStreamEnd(method, status);
  request_duration_[static_cast<int>(method)]->Observe(duration_s);
  if (method == Method::kPredict) {
    predict_duration_[static_cast<int>(map_source)]->Observe(duration_s);
  }
}

void Metrics::RecordStreamEnd(Method method, const absl::Status& status) {
  const int code = static_cast<int>(status.code());
  requests_[static_cast<int>(method)][code >= 0 && code < kNumCodes ? code : 2]->Increment();
  if (!status.ok()) failures_[static_cast<int>(ReasonOf(status))]->Increment();
}

void Metrics::RecordPredictScenes(int scenes) { scenes_per_request_->Observe(scenes); }

void Metrics::RecordSceneAgents(int agents) { agents_per_scene_->Observe(agents); }

void Metrics::RecordSceneLanes(scene::MapSource map_source, int lane_segments) {
  const MapSourceLabel label = map_source == scene::MapSource::kHd    ? MapSourceLabel::kHd
                               : map_source == scene::MapSource::kOsm ? MapSourceLabel::kOsm
                               : map_source == scene::MapSource::kLanelet2
                                   ? MapSourceLabel::kLanelet2
                                   : MapSourceLabel::kNone;
  lanes_per_scene_[static_cast<int>(label)]->Observe(lane_segments);
}

void Metrics::RecordRegionResolution(RegionResolution resolution) {
  region_resolutions_[static_cast<int>(resolution)]->Increment();
}

void Metrics::RecordStages(const scene::StageTimings& timings) {
  const double seconds[] = {timings.validate_s, timings.map_lookup_s, timings.preprocess_s,
                            timings.queue_s,    timings.model_s,      timings.postprocess_s};
  for (int s = 0; s < static_cast<int>(Stage::kAnswer); ++s) {
    stage_duration_[s]->Observe(seconds[s]);
  }
}

void Metrics::RecordStage(Stage stage, double seconds) {
  stage_duration_[static_cast<int>(stage)]->Observe(seconds);
}

}  // namespace hivt::serving
