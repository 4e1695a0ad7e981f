#include "serving/map_resolver.h"

#include <utility>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "map/hd_map_store.h"
#include "map/region_cache.h"

namespace hivt::serving {
namespace {

// The scene's inline map (parsed once, then cached by content) or the one the store holds.
absl::StatusOr<map::HdMapStore::Inserted> LookupHdMap(const scene::SceneInput& scene,
                                                      map::HdMapStore& store) {
  if (!scene.hd_map_json.empty()) return store.Insert(scene.hd_map_json, scene.hd_map_id);
  if (!scene.hd_map_id.empty()) {
    HIVT_ASSIGN_OR_RETURN(std::shared_ptr<const map::HdMap> map, store.Get(scene.hd_map_id));
    return map::HdMapStore::Inserted{scene.hd_map_id, std::move(map)};
  }
  return absl::NotFoundError("the scene carries no HD map");
}

std::string OsmVersion(const map::OsmRegion& region) {
  return absl::StrCat("osm:", region.city_code, "@", region.version,
                      " sha256:", region.source_sha256.substr(0, 12));
}

std::string Join(const std::string& a, const std::string& b) {
  return a.empty() ? b : absl::StrCat(a, "; ", b);
}

}  // namespace

std::string MapField(const scene::SceneInput& scene, scene::MapSource source) {
  if (source == scene::MapSource::kHd) {
    return scene.hd_map_json.empty() ? "hd_map.log_map_id" : "hd_map.av2_map_json";
  }
  return "map_source";
}

MapResolver::MapResolver(MapPolicy policy, map::HdMapStore& hd_maps, OsmRegionLookup osm_regions)
    : policy_(policy), hd_maps_(hd_maps), osm_regions_(std::move(osm_regions)) {}

absl::StatusOr<ResolvedMap> MapResolver::Resolve(const scene::SceneInput& scene,
                                                 absl::Time deadline) const {
  ResolvedMap resolved;
  const bool wants_hd =
      scene.map_source == scene::MapSource::kHd || scene.map_source == scene::MapSource::kAuto;
  const bool wants_osm = scene.map_source != scene::MapSource::kNone;
  std::string missing;  // why the better rungs were not taken
  bool found = false;
  if (wants_hd) {
    absl::StatusOr<map::HdMapStore::Inserted> hd = LookupHdMap(scene, hd_maps_);
    if (hd.ok()) {
      resolved.source = scene::MapSource::kHd;
      resolved.lanes = &hd->map->index;
      resolved.keep_alive = hd->map;
      resolved.version = absl::StrCat("hd:", hd->map_id);
      found = true;
    } else if (hd.status().code() == absl::StatusCode::kInvalidArgument ||
               hd.status().code() == absl::StatusCode::kResourceExhausted) {
      return MakeError(
          hd.status().code(), ErrorReason::kInvalidMap,
          absl::StrCat(MapField(scene, scene::MapSource::kHd), ": ", StatusDetail(hd.status())));
    } else if (scene.map_source == scene::MapSource::kHd) {
      missing = absl::StrCat("HD map unavailable: ", hd.status().message());
    }
  }
  if (!found && wants_osm &&
      (scene.map_source != scene::MapSource::kHd ||
       policy_.on_missing_map == MissingMapPolicy::kFallback)) {
    const absl::Time wait_until =
        policy_.while_osm_loading == WhileOsmLoading::kWait ? deadline : absl::InfinitePast();
    absl::StatusOr<std::shared_ptr<const map::OsmRegion>> osm =
        osm_regions_ ? osm_regions_(scene.city, wait_until)
                     : absl::NotFoundError("no OSM regions are configured");
    if (osm.ok()) {
      resolved.source = scene::MapSource::kOsm;
      resolved.lanes = &(*osm)->index;
      resolved.version = OsmVersion(**osm);
      resolved.keep_alive = *osm;
      found = true;
    } else if (osm.status().code() == absl::StatusCode::kUnavailable &&
               policy_.while_osm_loading != WhileOsmLoading::kFallback) {
      return MakeError(absl::StatusCode::kUnavailable, ErrorReason::kMapUnavailable,
                       absl::StrCat("map_source: ", StatusDetail(osm.status())));
    } else if (scene.map_source == scene::MapSource::kOsm) {
      missing = Join(missing, absl::StrCat("OSM region unavailable: ", osm.status().message()));
    }
  }
  const bool requested_missing = !found && (scene.map_source == scene::MapSource::kHd ||
                                            scene.map_source == scene::MapSource::kOsm);
  if (requested_missing && policy_.on_missing_map == MissingMapPolicy::kFailedPrecondition) {
    return MakeError(
        absl::StatusCode::kFailedPrecondition, ErrorReason::kMapUnavailable,
        absl::StrCat(scene.map_source == scene::MapSource::kHd ? "hd_map" : "map_source", ": ",
                     missing));
  }
  if (requested_missing || (found && resolved.source != scene.map_source &&
                            scene.map_source != scene::MapSource::kAuto)) {
    resolved.fallback_reason =
        absl::StrCat(missing, "; used ", std::string(scene::MapSourceName(resolved.source)));
  }
  return resolved;
}

}  // namespace hivt::serving
