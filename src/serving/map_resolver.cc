#include "serving/map_resolver.h"

#include <optional>
#include <utility>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "map/hd_map_store.h"
#include "map/region_cache.h"

namespace hivt::serving {
namespace {

// Where a scene brings its HD map, first found first (a session's pinned map replaces the rest).
enum class HdMapForm { kPinned, kInline, kContentId, kLogMapId, kNone };

HdMapForm FormOf(const scene::SceneInput& scene) {
  if (scene.hd_map_pinned != nullptr) return HdMapForm::kPinned;
  if (!scene.hd_map_json.empty()) return HdMapForm::kInline;
  if (!scene.hd_map_content_id.empty()) return HdMapForm::kContentId;
  if (!scene.hd_map_id.empty()) return HdMapForm::kLogMapId;
  return HdMapForm::kNone;
}

struct HdLookup {
  std::shared_ptr<const map::HdMap> map;
  std::string map_id;                   // the store's key; the version is "hd:<map_id>"
  bool by_content = false;              // `map_id` is the map's content id, not a name
  std::optional<InlineMapCheck> check;  // inline bytes and content ids only
};

// The scene's pinned map, its inline map (parsed once, then recognised by its bytes), or the one
// the store holds under its content id or log map id.
absl::StatusOr<HdLookup> LookupHdMap(const scene::SceneInput& scene, map::HdMapStore& store) {
  switch (FormOf(scene)) {
    case HdMapForm::kPinned:
      return HdLookup{scene.hd_map_pinned, scene.hd_map_pinned_id,
                      map::HdMapStore::IsContentId(scene.hd_map_pinned_id), std::nullopt};
    case HdMapForm::kInline: {
      HIVT_ASSIGN_OR_RETURN(map::HdMapStore::Inserted inserted,
                            store.Insert(scene.hd_map_json, scene.hd_map_id));
      return HdLookup{std::move(inserted.map), std::move(inserted.map_id), scene.hd_map_id.empty(),
                      inserted.parsed ? InlineMapCheck::kParsed : InlineMapCheck::kSame};
    }
    case HdMapForm::kContentId: {
      if (!map::HdMapStore::IsContentId(scene.hd_map_content_id)) {
        return absl::InvalidArgumentError("must be \"sha256:\" and 64 lower-case hex digits");
      }
      HIVT_ASSIGN_OR_RETURN(std::shared_ptr<const map::HdMap> map,
                            store.GetByContentId(scene.hd_map_content_id));
      return HdLookup{std::move(map), scene.hd_map_content_id, true, InlineMapCheck::kSame};
    }
    case HdMapForm::kLogMapId: {
      HIVT_ASSIGN_OR_RETURN(std::shared_ptr<const map::HdMap> map, store.Get(scene.hd_map_id));
      return HdLookup{std::move(map), scene.hd_map_id, false, std::nullopt};
    }
    case HdMapForm::kNone:
      break;
  }
  return absl::NotFoundError("the scene carries no HD map");
}

std::string OsmVersion(const map::OsmRegion& region) {
  return absl::StrCat("osm:", region.name, "@", region.version,
                      " sha256:", region.source_sha256.substr(0, 12));
}

std::string Join(const std::string& a, const std::string& b) {
  return a.empty() ? b : absl::StrCat(a, "; ", b);
}

}  // namespace

std::string MapField(const scene::SceneInput& scene, scene::MapSource source) {
  if (source != scene::MapSource::kHd) return "map_source";
  switch (FormOf(scene)) {
    case HdMapForm::kPinned:
      return "hd_map";  // the session's open brought it
    case HdMapForm::kInline:
      return "hd_map.av2_map_json";
    case HdMapForm::kContentId:
      return "hd_map.content_id";
    case HdMapForm::kLogMapId:
    case HdMapForm::kNone:
      break;
  }
  return "hd_map.log_map_id";
}

MapResolver::MapResolver(MapPolicy policy, map::HdMapStore& hd_maps, OsmRegionLookup osm_regions,
                         InlineMapObserver* observer)
    : policy_(policy),
      hd_maps_(hd_maps),
      osm_regions_(std::move(osm_regions)),
      observer_(observer) {}

absl::StatusOr<ResolvedMap> MapResolver::Resolve(const scene::SceneInput& scene,
                                                 absl::Time deadline) const {
  ResolvedMap resolved;
  const bool wants_hd =
      scene.map_source == scene::MapSource::kHd || scene.map_source == scene::MapSource::kAuto;
  const bool wants_osm = scene.map_source != scene::MapSource::kNone;
  std::string missing;  // why the better rungs were not taken
  bool found = false;
  if (wants_hd) {
    absl::StatusOr<HdLookup> hd = LookupHdMap(scene, hd_maps_);
    if (hd.ok()) {
      if (observer_ != nullptr && hd->check.has_value()) observer_->OnInlineMapCheck(*hd->check);
      resolved.source = scene::MapSource::kHd;
      resolved.lanes = &hd->map->index;
      resolved.keep_alive = hd->map;
      resolved.version = absl::StrCat("hd:", hd->map_id);
      if (hd->by_content) {
        resolved.used.content_id = std::move(hd->map_id);
      } else {
        resolved.used.name = std::move(hd->map_id);
      }
      found = true;
    } else if (hd.status().code() == absl::StatusCode::kNotFound &&
               FormOf(scene) == HdMapForm::kContentId) {
      // Never a fallback: the caller has the map and is to send it again.
      if (observer_ != nullptr) observer_->OnInlineMapCheck(InlineMapCheck::kNotFound);
      return MakeError(
          absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
          absl::StrCat("hd_map.content_id: ", StatusDetail(hd.status()), "; send the map inline"));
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
    // The edge settles every scene's region; a scene made in the core may name only its city.
    const std::string region = !scene.region.empty() || !scene.city
                                   ? scene.region
                                   : std::string(scene::CityCode(*scene.city));
    const absl::Time wait_until =
        policy_.while_osm_loading == WhileOsmLoading::kWait ? deadline : absl::InfinitePast();
    absl::StatusOr<std::shared_ptr<const map::OsmRegion>> osm =
        region.empty() ? absl::NotFoundError("no OSM region contains the scene")
        : osm_regions_ ? osm_regions_(region, wait_until)
                       : absl::NotFoundError("no OSM regions are configured");
    if (osm.ok()) {
      resolved.source = scene::MapSource::kOsm;
      resolved.lanes = &(*osm)->lanes();
      resolved.version = OsmVersion(**osm);
      resolved.used.name = (*osm)->name;
      resolved.used.version = (*osm)->version;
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
  resolved.used.source = resolved.source;
  if (requested_missing || (found && resolved.source != scene.map_source &&
                            scene.map_source != scene::MapSource::kAuto)) {
    resolved.fallback_reason =
        absl::StrCat(missing, "; used ", std::string(scene::MapSourceName(resolved.source)));
  }
  return resolved;
}

}  // namespace hivt::serving
