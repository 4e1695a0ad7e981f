// SceneSource: a scene directory (scenario.csv + log_map_archive_*.json, scene/scene_dir.h) with a
// map source, read and preprocessed by the same library calls and options the server uses:
// ReadScenarioCsv, LoadHdMapFile (HdMapStoreOptions) / LoadOsmRegion (RegionCacheOptions) /
// LoadLanelet2File, PreprocessScene.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "map/hd_map_loader.h"
#include "map/lane_index.h"
#include "map/lane_polyline.h"
#include "map/lanelet2_map.h"
#include "map/osm_region.h"
#include "scene/preprocess.h"
#include "scene/scenario_csv.h"
#include "scene/scene_input.h"

namespace hivt::inspect {

struct SceneSourceOptions {
  std::filesystem::path scene_dir;      // holds scenario.csv and (for HD) one log map archive
  std::filesystem::path scenario_file;  // empty: scene_dir / "scenario.csv"
  std::filesystem::path hd_map_file;    // empty: the one log_map_archive_*.json in scene_dir
  scene::MapSource map_source = scene::MapSource::kHd;  // kHd, kOsm, kLanelet2 or kNone
  std::filesystem::path osm_file;                       // required for kOsm
  std::filesystem::path lanelet2_file;                  // required for kLanelet2
  double map_radius_m = 100.0;                          // docs/spec/preprocessing.md 7.4 / 7.5
  absl::Status Validate() const;
};

// A scene as the model sees it. Not movable: `lanes` points into the map it owns.
struct LoadedScene {
  SceneSourceOptions options;  // with the default paths filled in
  scene::ScenarioFile scenario;
  std::optional<map::HdMap> hd_map;           // map source HD
  std::shared_ptr<const map::MapRegion> osm;  // map source OSM
  std::optional<map::Lanelet2Map> lanelet2;   // map source Lanelet2, in the scene's city frame
  const map::LaneIndex* lanes = nullptr;      // the map's segments, nullptr for NONE
  int num_map_polylines = 0;
  scene::EncodedScene encoded;

  LoadedScene() = default;
  LoadedScene(const LoadedScene&) = delete;
  LoadedScene& operator=(const LoadedScene&) = delete;
};

// What inspect reads Lanelet2 maps with: the defaults, with the server's HD centreline and index
// options (HdMapStoreOptions), as Lanelet2 lanes reach the model as HD lanes do.
map::Lanelet2Options InspectLanelet2Options();

// Reads, loads and preprocesses. Errors name the file (and for CSVs the line and column). With
// map source OSM or Lanelet2, a file that gives no lane segment within map_radius_m of the scene's
// agents is FAILED_PRECONDITION (it does not cover the scene, or belongs to another city).
absl::StatusOr<std::unique_ptr<LoadedScene>> LoadScene(const SceneSourceOptions& options);

// City-frame positions now (slot kNowStep) of the agents observed now, in file order: the agents
// the OSM selection of docs/spec/osm_map.md 9 measures against.
std::vector<map::Point2> AgentsNow(const scene::ScenarioFile& scenario);

}  // namespace hivt::inspect
