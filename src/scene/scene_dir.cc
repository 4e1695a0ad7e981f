#include "scene/scene_dir.h"

#include <algorithm>
#include <system_error>
#include <utility>

#include <absl/strings/str_cat.h>

#include "common/status_macros.h"
#include "map/log_map_archive.h"

namespace hivt::scene {
namespace {

absl::Status NotReadable(const std::filesystem::path& dir, const std::error_code& error) {
  return absl::NotFoundError(absl::StrCat(dir.string(), ": ", error.message()));
}

bool IsSceneDir(const std::filesystem::path& dir) {
  std::error_code error;
  return std::filesystem::is_regular_file(dir / kScenarioFileName, error);
}

absl::Status CollectSceneDirs(const std::filesystem::path& dir, int depth_left,
                              std::vector<std::filesystem::path>& found) {
  if (IsSceneDir(dir)) {
    found.push_back(dir);
    return absl::OkStatus();
  }
  if (depth_left == 0) return absl::OkStatus();
  std::error_code error;
  std::filesystem::directory_iterator it(dir, error);
  for (; !error && it != std::filesystem::directory_iterator(); it.increment(error)) {
    std::error_code type_error;
    if (!it->is_directory(type_error)) continue;  // follows links
    HIVT_RETURN_IF_ERROR(CollectSceneDirs(it->path(), depth_left - 1, found));
  }
  return error ? NotReadable(dir, error) : absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<std::filesystem::path>> FindSceneDirs(const std::filesystem::path& root,
                                                                 int max_depth) {
  std::error_code error;
  if (!std::filesystem::is_directory(root, error)) {
    return absl::NotFoundError(
        absl::StrCat(root.string(), ": no scene directory: not a directory"));
  }
  std::vector<std::filesystem::path> found;
  HIVT_RETURN_IF_ERROR(CollectSceneDirs(root, max_depth, found));
  std::sort(found.begin(), found.end());
  return found;
}

absl::StatusOr<std::filesystem::path> FindHdMapFile(const std::filesystem::path& scene_dir) {
  std::error_code error;
  if (!std::filesystem::is_directory(scene_dir, error)) {
    return absl::NotFoundError(absl::StrCat(scene_dir.string(), ": not a directory"));
  }
  std::vector<std::filesystem::path> found;
  std::filesystem::directory_iterator it(scene_dir, error);
  for (; !error && it != std::filesystem::directory_iterator(); it.increment(error)) {
    std::error_code type_error;
    if (map::IsLogMapArchiveName(it->path().filename().string()) &&
        it->is_regular_file(type_error)) {
      found.push_back(it->path());
    }
  }
  if (error) return NotReadable(scene_dir, error);
  if (found.empty()) {
    return absl::NotFoundError(
        absl::StrCat((scene_dir / absl::StrCat(map::kLogMapArchivePrefix, "*.json")).string(),
                     ": no HD map in the scene directory"));
  }
  if (found.size() > 1) {
    std::sort(found.begin(), found.end());
    return absl::InvalidArgumentError(
        absl::StrCat(scene_dir.string(), ": ", found.size(), " ", map::kLogMapArchivePrefix,
                     "*.json files (", found[0].filename().string(), ", ",
                     found[1].filename().string(), ", ...); a scene has one map"));
  }
  return found.front();
}

absl::StatusOr<SceneDir> ReadSceneDir(const std::filesystem::path& dir) {
  SceneDir scene_dir;
  scene_dir.dir = dir;
  HIVT_ASSIGN_OR_RETURN(scene_dir.scenario, ReadScenarioCsv(dir / kScenarioFileName));
  absl::StatusOr<std::filesystem::path> map = FindHdMapFile(dir);
  if (map.ok()) {
    scene_dir.hd_map_file = *std::move(map);
  } else if (!absl::IsNotFound(map.status())) {
    return map.status();
  }
  return scene_dir;
}

}  // namespace hivt::scene
