// Scene directories, as shared/data, the bundled data/scenes and hivt-synth-traffic lay them out:
// a scenario.csv (Argoverse 2 format) and, for a scene with an HD map, its one
// log_map_archive_*.json. The client, the trainer and hivt-inspect find and read them here.
#pragma once

#include <filesystem>
#include <optional>
#include <string_view>
#include <vector>

#include <absl/status/statusor.h>

#include "scene/scenario_csv.h"

namespace hivt::scene {

inline constexpr std::string_view kScenarioFileName = "scenario.csv";
inline constexpr int kAnyDepth = -1;

// The scene directories (those holding a scenario.csv) at `root` and up to `max_depth` levels
// below it (0: `root` only; kAnyDepth: no limit), sorted. A scene directory is not searched
// further; directory links are followed. NOT_FOUND when `root` is not a directory or a directory
// below it cannot be read.
absl::StatusOr<std::vector<std::filesystem::path>> FindSceneDirs(const std::filesystem::path& root,
                                                                 int max_depth = kAnyDepth);

// The one log_map_archive_*.json of a scene directory. NOT_FOUND when `scene_dir` is not a
// directory or holds none; INVALID_ARGUMENT when it holds several (which map is the scene's?).
absl::StatusOr<std::filesystem::path> FindHdMapFile(const std::filesystem::path& scene_dir);

struct SceneDir {
  std::filesystem::path dir;
  ScenarioFile scenario;                             // dir / scenario.csv
  std::optional<std::filesystem::path> hd_map_file;  // FindHdMapFile; nullopt when it has none
};

// Reads a scene directory: its scenario and where its HD map is (the map itself is read by
// whoever uses it: parsed by map::LoadHdMapFile, or sent inline). Fails as ReadScenarioCsv does,
// or as FindHdMapFile for anything but a directory without a map.
absl::StatusOr<SceneDir> ReadSceneDir(const std::filesystem::path& dir);

}  // namespace hivt::scene
