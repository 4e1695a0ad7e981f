#include "inspect/scene_source.h"

#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "geo/city_frame.h"
#include "map/hd_map_store.h"
#include "map/region_cache.h"
#include "scene/rules.h"
#include "scene/scene_dir.h"

namespace hivt::inspect {

absl::Status SceneSourceOptions::Validate() const {
  if (scene_dir.empty() && scenario_file.empty()) {
    return absl::InvalidArgumentError("--scene: a scene directory is required");
  }
  if (map_source != scene::MapSource::kHd && map_source != scene::MapSource::kOsm &&
      map_source != scene::MapSource::kNone) {
    return absl::InvalidArgumentError("--map-source: expected hd, osm or none");
  }
  if (map_source == scene::MapSource::kOsm && osm_file.empty()) {
    return absl::InvalidArgumentError("--osm: required with --map-source osm");
  }
  if (!(map_radius_m > 0.0)) return absl::InvalidArgumentError("--map-radius: must be positive");
  return absl::OkStatus();
}

std::vector<map::Point2> AgentsNow(const scene::ScenarioFile& scenario) {
  std::vector<map::Point2> points;
  for (const scene::AgentInput& agent : scenario.scene.agents) {
    if (!scene::IsValidNow(agent)) continue;
    points.push_back(map::Point2{agent.history.back().x_m, agent.history.back().y_m});
  }
  return points;
}

absl::StatusOr<std::unique_ptr<LoadedScene>> LoadScene(const SceneSourceOptions& options) {
  if (absl::Status status = options.Validate(); !status.ok()) return status;
  auto loaded = std::make_unique<LoadedScene>();
  loaded->options = options;
  SceneSourceOptions& resolved = loaded->options;
  if (resolved.scenario_file.empty()) {
    resolved.scenario_file = resolved.scene_dir / scene::kScenarioFileName;
  }

  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(resolved.scenario_file);
  if (!scenario.ok()) return scenario.status();
  loaded->scenario = *std::move(scenario);

  switch (resolved.map_source) {
    case scene::MapSource::kHd: {
      if (resolved.hd_map_file.empty()) {
        absl::StatusOr<std::filesystem::path> found = scene::FindHdMapFile(resolved.scene_dir);
        if (!found.ok()) return found.status();
        resolved.hd_map_file = *found;
      }
      absl::StatusOr<map::HdMap> hd_map =
          map::LoadHdMapFile(resolved.hd_map_file, map::HdMapStoreOptions().map);
      if (!hd_map.ok()) return hd_map.status();
      loaded->hd_map = *std::move(hd_map);
      loaded->lanes = &loaded->hd_map->index;
      loaded->num_map_polylines = static_cast<int>(loaded->hd_map->centerlines.size());
      break;
    }
    case scene::MapSource::kOsm: {
      const std::string& region = loaded->scenario.scene.region;
      absl::StatusOr<geo::CityFrameParams> frame = geo::FindAv2CityFrame(region);
      if (!frame.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat(resolved.scenario_file.string(), ": OSM lanes of the region ", region,
                         " need its frame; inspect reads OSM lanes in the AV2 cities"));
      }
      absl::StatusOr<std::shared_ptr<const map::OsmRegion>> osm =
          map::LoadOsmRegion(resolved.osm_file, region, *frame, map::RegionCacheOptions().region);
      if (!osm.ok()) return osm.status();
      loaded->osm = *std::move(osm);
      loaded->lanes = &loaded->osm->index;
      loaded->num_map_polylines = static_cast<int>(loaded->osm->report.num_polylines);
      break;
    }
    default:
      break;
  }

  scene::PreprocessOptions preprocess;
  preprocess.map_radius_m = resolved.map_radius_m;
  const scene::GroundTruth truth{loaded->scenario.futures, loaded->scenario.object_categories};
  absl::StatusOr<scene::EncodedScene> encoded =
      scene::PreprocessScene(loaded->scenario.scene, loaded->lanes, preprocess, truth);
  if (!encoded.ok()) {
    return absl::Status(encoded.status().code(), absl::StrCat(resolved.scenario_file.string(), ": ",
                                                              encoded.status().message()));
  }
  loaded->encoded = *std::move(encoded);
  if (resolved.map_source == scene::MapSource::kOsm && loaded->encoded.lane_segments.empty()) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "%s: does not cover the scene: no road segment within %g m of its %d agents in the %s "
        "city frame (%d road polylines in the file)",
        resolved.osm_file.string(), resolved.map_radius_m, loaded->encoded.num_nodes,
        loaded->scenario.scene.region, loaded->num_map_polylines));
  }
  return loaded;
}

}  // namespace hivt::inspect
