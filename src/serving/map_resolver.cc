#include "serving/map_resolver.h"

#include <optional>
#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "geo/city_frame.h"
#include "map/hd_map_store.h"
#include "map/lanelet2_map.h"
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

// Where a scene brings its Lanelet2 map, first found first.
enum class Lanelet2Form { kInline, kContentId, kName, kNone };

Lanelet2Form Lanelet2FormOf(const scene::SceneInput& scene) {
  if (!scene.lanelet2_xml.empty()) return Lanelet2Form::kInline;
  if (!scene.lanelet2_content_id.empty()) return Lanelet2Form::kContentId;
  if (!scene.lanelet2_name.empty()) return Lanelet2Form::kName;
  return Lanelet2Form::kNone;
}

// The frame the scene's states are in: settled at the edge, else its city's.
absl::StatusOr<geo::CityFrameParams> SceneFrame(const scene::SceneInput& scene) {
  if (scene.frame.has_value()) return *scene.frame;
  if (scene.city.has_value()) return geo::FindAv2CityFrame(scene::CityCode(*scene.city));
  return absl::InternalError("the scene has no frame to build its Lanelet2 map in");
}

// Inline Lanelet2 maps built in one frame: their own namespace in the store.
std::string Lanelet2KeyPrefix(const geo::CityFrameParams& frame) {
  return absl::StrFormat("lanelet2@%d:%.17g:%.17g/", frame.utm_zone, frame.origin_easting_m,
                         frame.origin_northing_m);
}

struct Lanelet2Lookup {
  std::shared_ptr<const void> keep_alive;
  const map::LaneSource* lanes = nullptr;
  std::string version;
  scene::MapUsed used;
  std::optional<InlineMapCheck> check;
};

std::string DescribeFrame(const geo::CityFrameParams& frame) {
  return absl::StrFormat("UTM %dN minus (%.3f, %.3f)", frame.utm_zone, frame.origin_easting_m,
                         frame.origin_northing_m);
}

absl::StatusOr<Lanelet2Lookup> LookupLanelet2Map(const scene::SceneInput& scene,
                                                 map::HdMapStore& store, const Lanelet2Maps& maps,
                                                 absl::Time wait_until) {
  Lanelet2Lookup found;
  found.used.source = scene::MapSource::kLanelet2;
  const Lanelet2Form form = Lanelet2FormOf(scene);
  if (form == Lanelet2Form::kName) {
    if (!maps.preloaded) return absl::NotFoundError("no Lanelet2 maps are preloaded");
    HIVT_ASSIGN_OR_RETURN(std::shared_ptr<const map::MapRegion> map,
                          maps.preloaded(scene.lanelet2_name, wait_until));
    HIVT_ASSIGN_OR_RETURN(const geo::CityFrameParams frame, SceneFrame(scene));
    if (!geo::SameGrid(map->frame, frame)) {
      return absl::InvalidArgumentError(
          absl::StrCat("map \"", map->name, "\" is built in ", DescribeFrame(map->frame),
                       ", the frame of its region; the scene is served in ", DescribeFrame(frame),
                       ": send the scene in the map's region"));
    }
    found.lanes = &map->lanes();
    found.version = absl::StrCat("lanelet2:", map->name, "@", map->version,
                                 " sha256:", map->source_sha256.substr(0, 12));
    found.used.name = map->name;
    found.used.version = map->version;
    found.keep_alive = std::move(map);
    return found;
  }
  if (form == Lanelet2Form::kNone) return absl::NotFoundError("the scene carries no Lanelet2 map");
  HIVT_ASSIGN_OR_RETURN(const geo::CityFrameParams frame, SceneFrame(scene));
  std::shared_ptr<const map::HdMap> map;
  std::string content_id;
  if (form == Lanelet2Form::kInline) {
    map::HdMapStore::Format format;
    format.key_prefix = Lanelet2KeyPrefix(frame);
    format.parse = [&frame, &maps](absl::string_view bytes) -> absl::StatusOr<map::HdMap> {
      HIVT_ASSIGN_OR_RETURN(map::Lanelet2Map parsed,
                            map::ParseLanelet2Map(bytes, frame, maps.options));
      return std::move(parsed.lanes);
    };
    HIVT_ASSIGN_OR_RETURN(map::HdMapStore::Inserted inserted,
                          store.InsertAs(format, scene.lanelet2_xml));
    map = std::move(inserted.map);
    content_id = std::move(inserted.map_id);
    found.check = inserted.parsed ? InlineMapCheck::kParsed : InlineMapCheck::kSame;
  } else {
    if (!map::HdMapStore::IsContentId(scene.lanelet2_content_id)) {
      return absl::InvalidArgumentError("must be \"sha256:\" and 64 lower-case hex digits");
    }
    HIVT_ASSIGN_OR_RETURN(
        map, store.GetByContentId(scene.lanelet2_content_id, Lanelet2KeyPrefix(frame)));
    content_id = scene.lanelet2_content_id;
    found.check = InlineMapCheck::kSame;
  }
  found.lanes = &map->index;
  found.keep_alive = std::move(map);
  found.version = absl::StrCat("lanelet2:", content_id);
  found.used.content_id = std::move(content_id);
  return found;
}

std::string OsmVersion(const map::MapRegion& region) {
  return absl::StrCat("osm:", region.name, "@", region.version,
                      " sha256:", region.source_sha256.substr(0, 12));
}

std::string Join(const std::string& a, const std::string& b) {
  return a.empty() ? b : absl::StrCat(a, "; ", b);
}

}  // namespace

std::string MapField(const scene::SceneInput& scene, scene::MapSource source) {
  if (source == scene::MapSource::kLanelet2) {
    switch (Lanelet2FormOf(scene)) {
      case Lanelet2Form::kInline:
        return "lanelet2_map.osm_xml";
      case Lanelet2Form::kContentId:
        return "lanelet2_map.content_id";
      case Lanelet2Form::kName:
      case Lanelet2Form::kNone:
        break;
    }
    return "lanelet2_map.name";
  }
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
                         InlineMapObserver* observer, Lanelet2Maps lanelet2)
    : policy_(policy),
      hd_maps_(hd_maps),
      osm_regions_(std::move(osm_regions)),
      observer_(observer),
      lanelet2_(std::move(lanelet2)) {}

absl::StatusOr<ResolvedMap> MapResolver::Resolve(const scene::SceneInput& scene,
                                                 absl::Time deadline) const {
  ResolvedMap resolved;
  const scene::MapSource requested = scene.map_source;
  // The rungs below the requested one are taken by AUTO, and by a requested map that is missing
  // when the policy falls back.
  const bool may_fall =
      requested == scene::MapSource::kAuto || policy_.on_missing_map == MissingMapPolicy::kFallback;
  const bool wants_hd = requested == scene::MapSource::kHd || requested == scene::MapSource::kAuto;
  const bool wants_lanelet2 = requested == scene::MapSource::kLanelet2 ||
                              (wants_hd && (requested == scene::MapSource::kAuto || may_fall));
  const absl::Time wait_until =
      policy_.while_osm_loading == WhileOsmLoading::kWait ? deadline : absl::InfinitePast();
  std::string missing;  // why the better rungs were not taken
  bool found = false;
  if (wants_hd) {
    absl::StatusOr<HdLookup> hd = LookupHdMap(scene, hd_maps_);
    if (hd.ok()) {
      if (observer_ != nullptr && hd->check.has_value()) {
        observer_->OnInlineMapCheck(scene::MapSource::kHd, *hd->check);
      }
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
      if (observer_ != nullptr) {
        observer_->OnInlineMapCheck(scene::MapSource::kHd, InlineMapCheck::kNotFound);
      }
      return MakeError(
          absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
          absl::StrCat("hd_map.content_id: ", StatusDetail(hd.status()), "; send the map inline"));
    } else if (hd.status().code() == absl::StatusCode::kInvalidArgument ||
               hd.status().code() == absl::StatusCode::kResourceExhausted) {
      return MakeError(
          hd.status().code(), ErrorReason::kInvalidMap,
          absl::StrCat(MapField(scene, scene::MapSource::kHd), ": ", StatusDetail(hd.status())));
    } else if (requested == scene::MapSource::kHd) {
      missing = absl::StrCat("HD map unavailable: ", hd.status().message());
    }
  }
  // A scene that brings no Lanelet2 map has no such rung: HD falls straight to OSM.
  if (!found && wants_lanelet2 &&
      (requested == scene::MapSource::kLanelet2 || Lanelet2FormOf(scene) != Lanelet2Form::kNone)) {
    const std::string field = MapField(scene, scene::MapSource::kLanelet2);
    absl::StatusOr<Lanelet2Lookup> lanelet2 =
        LookupLanelet2Map(scene, hd_maps_, lanelet2_, wait_until);
    const Lanelet2Form form = Lanelet2FormOf(scene);
    if (lanelet2.ok()) {
      if (observer_ != nullptr && lanelet2->check.has_value()) {
        observer_->OnInlineMapCheck(scene::MapSource::kLanelet2, *lanelet2->check);
      }
      resolved.source = scene::MapSource::kLanelet2;
      resolved.lanes = lanelet2->lanes;
      resolved.keep_alive = std::move(lanelet2->keep_alive);
      resolved.version = std::move(lanelet2->version);
      resolved.used = std::move(lanelet2->used);
      found = true;
    } else if (lanelet2.status().code() == absl::StatusCode::kNotFound &&
               form == Lanelet2Form::kContentId) {
      if (observer_ != nullptr) {
        observer_->OnInlineMapCheck(scene::MapSource::kLanelet2, InlineMapCheck::kNotFound);
      }
      return MakeError(
          absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
          absl::StrCat(field, ": ", StatusDetail(lanelet2.status()), "; send the map inline"));
    } else if (lanelet2.status().code() == absl::StatusCode::kInvalidArgument ||
               lanelet2.status().code() == absl::StatusCode::kResourceExhausted) {
      return MakeError(lanelet2.status().code(), ErrorReason::kInvalidMap,
                       absl::StrCat(field, ": ", StatusDetail(lanelet2.status())));
    } else if (lanelet2.status().code() == absl::StatusCode::kUnavailable &&
               policy_.while_osm_loading != WhileOsmLoading::kFallback) {
      return MakeError(absl::StatusCode::kUnavailable, ErrorReason::kMapUnavailable,
                       absl::StrCat(field, ": ", StatusDetail(lanelet2.status())));
    } else if (lanelet2.status().code() == absl::StatusCode::kInternal) {
      return lanelet2.status();
    } else if (requested == scene::MapSource::kLanelet2 || requested == scene::MapSource::kHd) {
      missing =
          Join(missing, absl::StrCat("Lanelet2 map unavailable: ", lanelet2.status().message()));
    }
  }
  if (!found && requested != scene::MapSource::kNone &&
      (requested == scene::MapSource::kOsm || may_fall)) {
    // The edge settles every scene's region; a scene made in the core may name only its city.
    const std::string region = !scene.region.empty() || !scene.city
                                   ? scene.region
                                   : std::string(scene::CityCode(*scene.city));
    absl::StatusOr<std::shared_ptr<const map::MapRegion>> osm =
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
    } else if (requested == scene::MapSource::kOsm) {
      missing = Join(missing, absl::StrCat("OSM region unavailable: ", osm.status().message()));
    }
  }
  const bool requested_missing =
      !found && (requested == scene::MapSource::kHd || requested == scene::MapSource::kOsm ||
                 requested == scene::MapSource::kLanelet2);
  if (requested_missing && policy_.on_missing_map == MissingMapPolicy::kFailedPrecondition) {
    const char* field = requested == scene::MapSource::kHd         ? "hd_map"
                        : requested == scene::MapSource::kLanelet2 ? "lanelet2_map"
                                                                   : "map_source";
    return MakeError(absl::StatusCode::kFailedPrecondition, ErrorReason::kMapUnavailable,
                     absl::StrCat(field, ": ", missing));
  }
  resolved.used.source = resolved.source;
  if (requested_missing ||
      (found && resolved.source != requested && requested != scene::MapSource::kAuto)) {
    resolved.fallback_reason =
        absl::StrCat(missing, "; used ", std::string(scene::MapSourceName(resolved.source)));
  }
  return resolved;
}

}  // namespace hivt::serving
