// MapResolver: the map ladder. A scene asks for a map source (HD, OSM, none or AUTO); the resolver
// finds the lanes it gets: its inline or preloaded HD map from the store, its OSM region
// from the region cache, or none, taking the next rung when the requested map cannot be had (HD ->
// OSM -> none) under a MapPolicy, and saying why in the fallback reason.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "scene/scene_input.h"

namespace hivt::map {
class HdMapStore;
class LaneSource;
struct OsmRegion;
}  // namespace hivt::map

namespace hivt::serving {

// What happens when the scene's requested map cannot be had.
enum class MissingMapPolicy {
  kFallback,            // next rung: HD -> OSM -> no map; flagged
  kFailedPrecondition,  // FAILED_PRECONDITION naming the missing map
};

// What a scene asking for OSM gets while its region is still loading.
enum class WhileOsmLoading {
  kWait,         // wait for the load until the request's deadline, then UNAVAILABLE
  kUnavailable,  // UNAVAILABLE at once (retriable)
  kFallback,     // the next rung at once (no map), flagged
};

struct MapPolicy {
  MissingMapPolicy on_missing_map = MissingMapPolicy::kFallback;  // predictor.on_missing_map
  WhileOsmLoading while_osm_loading = WhileOsmLoading::kWait;     // maps.osm.while_loading
};

// The ready OSM region by name, waiting for a load in progress until `deadline`: NOT_FOUND
// without a configured region, FAILED_PRECONDITION when it failed to load, UNAVAILABLE while it
// is still loading (map::RegionCache::Get). The shared pointer keeps the region alive for the
// request even if the cache evicts or reloads it.
using OsmRegionLookup = std::function<absl::StatusOr<std::shared_ptr<const map::OsmRegion>>(
    const std::string& region, absl::Time deadline)>;

// How a scene's inline HD map or content id was answered (hivt_inline_map_checks_total).
enum class InlineMapCheck {
  kSame,      // the store held these bytes or this content id: no hash, no parse
  kParsed,    // bytes not held before: hashed and parsed
  kNotFound,  // a content id the store does not hold (never sent, or evicted)
};

class InlineMapObserver {
 public:
  virtual ~InlineMapObserver() = default;
  virtual void OnInlineMapCheck(InlineMapCheck result) = 0;
};

// The lanes a scene gets.
struct ResolvedMap {
  scene::MapSource source = scene::MapSource::kNone;  // the map used: HD, OSM or none
  const map::LaneSource* lanes = nullptr;             // null for none
  std::shared_ptr<const void> keep_alive;             // holds `lanes` until the forward is done
  std::string version;          // "hd:<map id>" or "osm:<region>@<version> sha256:<12 hex>"
  std::string fallback_reason;  // empty: the requested map was used
  scene::MapUsed used;          // the map used, as fields (SceneForecast::map)
};

// Thread-safe (the store and the lookup are).
class MapResolver {
 public:
  // `hd_maps` must outlive the resolver; `osm_regions` may be empty (no OSM regions). `observer`,
  // when given, must outlive the resolver too; it hears once per scene whose inline map or
  // content id the store answered (not for one that is malformed or does not parse).
  MapResolver(MapPolicy policy, map::HdMapStore& hd_maps, OsmRegionLookup osm_regions,
              InlineMapObserver* observer = nullptr);

  // A scene's HD map is, first found first: the session's pinned map (used as is), its inline
  // JSON, its content id, its log map id. INVALID_ARGUMENT / RESOURCE_EXHAUSTED for an inline map
  // that does not parse or fit or a malformed content id (reason invalid_map, naming the scene
  // field); NOT_FOUND (map_unavailable) for a content id the store does not hold, whatever the
  // policy, so that the caller sends the map again; FAILED_PRECONDITION for a missing map under
  // on_missing_map fail; UNAVAILABLE while the scene's OSM region loads (unless while_loading is
  // fallback). `deadline` bounds the wait for a region that is loading.
  absl::StatusOr<ResolvedMap> Resolve(const scene::SceneInput& scene, absl::Time deadline) const;

  const MapPolicy& policy() const { return policy_; }

 private:
  const MapPolicy policy_;
  map::HdMapStore& hd_maps_;
  const OsmRegionLookup osm_regions_;
  InlineMapObserver* const observer_;
};

// The scene field (relative to the scene) that names the map a scene brings or asks for from
// `source`: "hd_map" (a session's pinned map), "hd_map.av2_map_json", "hd_map.content_id",
// "hd_map.log_map_id" or "map_source".
std::string MapField(const scene::SceneInput& scene, scene::MapSource source);

}  // namespace hivt::serving
