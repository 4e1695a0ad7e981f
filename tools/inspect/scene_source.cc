#include "inspect/scene_source.h"

#include <algorithm>
#include <system_error>
#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "geo/city_frame.h"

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

std::optional<scene::MapSource> ParseMapSource(const std::string& name) {
  if (name == "hd") return scene::MapSource::kHd;
  if (name == "osm") return scene::MapSource::kOsm;
  if (name == "none") return scene::MapSource::kNone;
  return std::nullopt;
}

absl::StatusOr<std::filesystem::path> FindHdMapFile(const std::filesystem::path& scene_dir) {
  std::error_code error;
  if (!std::filesystem::is_directory(scene_dir, error)) {
    return absl::NotFoundError(absl::StrCat(scene_dir.string(), ": not a directory"));
  }
  std::vector<std::filesystem::path> found;
  for (const auto& entry : std::filesystem::directory_iterator(scene_dir, error)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("log_map_archive_", 0) == 0 && entry.path().extension() == ".json") {
      found.push_back(entry.path());
    }
  }
  if (found.empty()) {
    return absl::NotFoundError(absl::StrCat((scene_dir / "log_map_archive_*.json").string(),
                                            ": no HD map in the scene directory"));
  }
  if (found.size() > 1) {
    std::sort(found.begin(), found.end());
    return absl::InvalidArgumentError(
        absl::StrCat(scene_dir.string(), ": ", found.size(), " log_map_archive_*.json files (",
                     found[0].filename().string(), ", ", found[1].filename().string(),
                     ", ...); name one with --map"));
  }
  return found.front();
}

absl::StatusOr<map::OsmLanes> LoadOsmForCity(const std::filesystem::path& osm_file,
                                             scene::City city) {
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame =
      geo::CityFrame::Create(scene::CityName(city));
  if (!frame.ok()) return frame.status();
  return map::LoadOsmLanes(osm_file, **frame);
}

std::vector<map::Point2> AgentsNow(const scene::ScenarioFile& scenario) {
  std::vector<map::Point2> points;
  for (const scene::AgentInput& agent : scenario.scene.agents) {
    if (agent.history.empty() || !agent.history.back().valid) continue;
    points.push_back(map::Point2{agent.history.back().x_m, agent.history.back().y_m});
  }
  return points;
}

absl::StatusOr<std::shared_ptr<const OsmCityMap>> LoadOsmCityMap(
    const std::filesystem::path& osm_file, scene::City city) {
  absl::StatusOr<map::OsmLanes> lanes = LoadOsmForCity(osm_file, city);
  if (!lanes.ok()) return lanes.status();
  absl::StatusOr<map::LaneIndex> index = map::LaneIndex::Build(lanes->polylines);
  if (!index.ok()) {
    return absl::Status(index.status().code(),
                        absl::StrCat(osm_file.string(), ": ", index.status().message()));
  }
  auto city_map = std::make_shared<OsmCityMap>();
  city_map->lanes = *std::move(lanes);
  city_map->index = *std::move(index);
  return city_map;
}

absl::StatusOr<std::unique_ptr<LoadedScene>> LoadScene(const SceneSourceOptions& options) {
  if (absl::Status status = options.Validate(); !status.ok()) return status;
  auto loaded = std::make_unique<LoadedScene>();
  loaded->options = options;
  SceneSourceOptions& resolved = loaded->options;
  if (resolved.scenario_file.empty()) resolved.scenario_file = resolved.scene_dir / "scenario.csv";

  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(resolved.scenario_file);
  if (!scenario.ok()) return scenario.status();
  loaded->scenario = *std::move(scenario);

  switch (resolved.map_source) {
    case scene::MapSource::kHd: {
      if (resolved.hd_map_file.empty()) {
        absl::StatusOr<std::filesystem::path> found = FindHdMapFile(resolved.scene_dir);
        if (!found.ok()) return found.status();
        resolved.hd_map_file = *found;
      }
      absl::StatusOr<map::HdMap> hd_map = map::LoadHdMapFile(resolved.hd_map_file);
      if (!hd_map.ok()) return hd_map.status();
      loaded->hd_map = *std::move(hd_map);
      loaded->lanes = &loaded->hd_map->index;
      loaded->num_map_polylines = static_cast<int>(loaded->hd_map->centerlines.size());
      break;
    }
    case scene::MapSource::kOsm: {
      loaded->osm = resolved.osm_map;
      if (!loaded->osm) {
        absl::StatusOr<std::shared_ptr<const OsmCityMap>> osm =
            LoadOsmCityMap(resolved.osm_file, loaded->scenario.scene.city);
        if (!osm.ok()) return osm.status();
        loaded->osm = *std::move(osm);
      }
      loaded->lanes = &loaded->osm->index;
      loaded->num_map_polylines = static_cast<int>(loaded->osm->lanes.polylines.size());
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
        std::string(scene::CityCode(loaded->scenario.scene.city)), loaded->num_map_polylines));
  }
  return loaded;
}

}  // namespace hivt::inspect
