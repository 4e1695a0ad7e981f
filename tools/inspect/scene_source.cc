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
  if (map_source == scene::MapSource::kAuto) {
    return absl::InvalidArgumentError("--map-source: expected hd, osm, lanelet2 or none");
  }
  if (map_source == scene::MapSource::kOsm && osm_file.empty()) {
    return absl::InvalidArgumentError("--osm: required with --map-source osm");
  }
  if (map_source == scene::MapSource::kLanelet2 && lanelet2_file.empty()) {
    return absl::InvalidArgumentError("--lanelet2: required with --map-source lanelet2");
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

map::Lanelet2Options InspectLanelet2Options() {
  map::Lanelet2Options options;
  options.hd = map::HdMapStoreOptions().map;
  return options;
}

namespace {

// The AV2 city frame a map file of `kind` ("OSM", "Lanelet2") is read into for the scene.
absl::StatusOr<geo::CityFrameParams> SceneCityFrame(const LoadedScene& loaded,
                                                    absl::string_view kind) {
  const std::string& region = loaded.scenario.scene.region;
  absl::StatusOr<geo::CityFrameParams> frame = geo::FindAv2CityFrame(region);
  if (!frame.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(loaded.options.scenario_file.string(), ": ", kind, " lanes of the region ",
                     region, " need its frame; inspect reads ", kind, " lanes in the AV2 cities"));
  }
  return frame;
}

}  // namespace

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
      absl::StatusOr<geo::CityFrameParams> frame = SceneCityFrame(*loaded, "OSM");
      if (!frame.ok()) return frame.status();
      absl::StatusOr<std::shared_ptr<const map::MapRegion>> osm =
          map::LoadOsmRegion(resolved.osm_file, region, *frame, map::RegionCacheOptions().region);
      if (!osm.ok()) return osm.status();
      loaded->osm = *std::move(osm);
      loaded->lanes = &loaded->osm->index;
      loaded->num_map_polylines = static_cast<int>(loaded->osm->report.num_polylines);
      break;
    }
    case scene::MapSource::kLanelet2: {
      absl::StatusOr<geo::CityFrameParams> frame = SceneCityFrame(*loaded, "Lanelet2");
      if (!frame.ok()) return frame.status();
      absl::StatusOr<map::Lanelet2Map> lanelet2 =
          map::LoadLanelet2File(resolved.lanelet2_file, *frame, InspectLanelet2Options());
      if (!lanelet2.ok()) return lanelet2.status();
      loaded->lanelet2 = *std::move(lanelet2);
      loaded->lanes = &loaded->lanelet2->lanes.index;
      loaded->num_map_polylines = static_cast<int>(loaded->lanelet2->lanes.centerlines.size());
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
  // An HD map is the scene's own; an OSM or Lanelet2 file may be of somewhere else.
  const bool osm = resolved.map_source == scene::MapSource::kOsm;
  if ((osm || resolved.map_source == scene::MapSource::kLanelet2) &&
      loaded->encoded.lane_segments.empty()) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "%s: does not cover the scene: no %s segment within %g m of its %d agents in the %s "
        "city frame (%d %s polylines in the file)",
        (osm ? resolved.osm_file : resolved.lanelet2_file).string(), osm ? "road" : "lane",
        resolved.map_radius_m, loaded->encoded.num_nodes, loaded->scenario.scene.region,
        loaded->num_map_polylines, osm ? "road" : "lane"));
  }
  return loaded;
}

}  // namespace hivt::inspect
