// MapResolver: the map ladder. A scene asks for a map source (HD, Lanelet2, OSM, none or AUTO); the
// resolver finds the lanes it gets: its inline or preloaded HD map from the store, its inline
// Lanelet2 map (built in the scene's frame, held by the store) or preloaded one, its OSM region
// from the region cache, or none, taking the next rung when the requested map cannot be had (HD ->
// Lanelet2 -> OSM -> none) under a MapPolicy, and saying why in the fallback reason. A rung exists
// only when the scene brings it: an HD or Lanelet2 map inline, by id or name; OSM by region.
#pragma once

#include <functional>
#include <memory>
#include <string>

#include <absl/status/statusor.h>
#include <absl/time/time.h>

#include "map/lanelet2_map.h"
#include "scene/scene_input.h"

namespace hivt::map {
class HdMapStore;
class LaneSource;
struct MapRegion;
}  // namespace hivt::map

namespace hivt::serving {

// What happens when the scene's requested map cannot be had.
enum class MissingMapPolicy {
  kFallback,            // next rung: HD -> Lanelet2 -> OSM -> no map; flagged
  kFailedPrecondition,  // FAILED_PRECONDITION naming the missing map
};

// What a scene asking for OSM gets while its region is still loading (also a preloaded Lanelet2
// map still loading at start).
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
using OsmRegionLookup = std::function<absl::StatusOr<std::shared_ptr<const map::MapRegion>>(
    const std::string& region, absl::Time deadline)>;

// The Lanelet2 rung: preloaded maps by name (the RegionCache of maps.lanelet2, as
// OsmRegionLookup; empty: none configured), and how inline maps are read.
struct Lanelet2Maps {
  OsmRegionLookup preloaded;
  map::Lanelet2Options options;
};

// How a scene's inline HD or Lanelet2 map or content id was answered
// (hivt_inline_map_checks_total).
enum class InlineMapCheck {
  kSame,      // the store held these bytes or this content id: no hash, no parse
  kParsed,    // bytes not held before: hashed and parsed
  kNotFound,  // a content id the store does not hold (never sent, or evicted)
};

class InlineMapObserver {
 public:
  virtual ~InlineMapObserver() = default;
  // `source`: kHd or kLanelet2.
  virtual void OnInlineMapCheck(scene::MapSource source, InlineMapCheck result) = 0;
};

// The lanes a scene gets.
struct ResolvedMap {
  scene::MapSource source = scene::MapSource::kNone;  // the map used: HD, Lanelet2, OSM or none
  const map::LaneSource* lanes = nullptr;             // null for none
  std::shared_ptr<const void> keep_alive;             // holds `lanes` until the forward is done
  // "hd:<map id>", "lanelet2:<name>@<version> sha256:<12 hex>", "lanelet2:sha256:<64 hex>" or
  // "osm:<region>@<version> sha256:<12 hex>"
  std::string version;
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
              InlineMapObserver* observer = nullptr, Lanelet2Maps lanelet2 = {});

  // A scene's HD map is, first found first: the session's pinned map (used as is), its inline
  // JSON, its content id, its log map id. INVALID_ARGUMENT / RESOURCE_EXHAUSTED for an inline map
  // that does not parse or fit or a malformed content id (reason invalid_map, naming the scene
  // field); NOT_FOUND (map_unavailable) for a content id the store does not hold, whatever the
  // policy, so that the caller sends the map again; FAILED_PRECONDITION for a missing map under
  // on_missing_map fail; UNAVAILABLE while the scene's OSM region loads (unless while_loading is
  // fallback). `deadline` bounds the wait for a region that is loading.
  //
  // A Lanelet2 map is, first found first: its inline XML (built in the
  // scene's frame, SceneInput::frame, else its city's; parsed once per frame, then recognised by
  // its bytes), its content id (in that frame), a preloaded map's name. As HD, with the errors of
  // lanelet2_map.*, and INVALID_ARGUMENT for a preloaded map built in another frame than the
  // scene's.
  absl::StatusOr<ResolvedMap> Resolve(const scene::SceneInput& scene, absl::Time deadline) const;

  const MapPolicy& policy() const { return policy_; }

 private:
  const MapPolicy policy_;
  map::HdMapStore& hd_maps_;
  const OsmRegionLookup osm_regions_;
  InlineMapObserver* const observer_;
  const Lanelet2Maps lanelet2_;
};

// The scene field (relative to the scene) that names the map a scene brings or asks for from
// `source`: "hd_map" (a session's pinned map), "hd_map.av2_map_json", "hd_map.content_id",
// "hd_map.log_map_id", "lanelet2_map.osm_xml",
// "lanelet2_map.content_id", "lanelet2_map.name" or "map_source".
std::string MapField(const scene::SceneInput& scene, scene::MapSource source);

}  // namespace hivt::serving
