// ReadScenarioCsv: an Argoverse 2 scenario.csv (one row per track and time step 0-109) as a
// SceneInput with 50-slot histories plus the ground-truth future, per
// docs/spec/preprocessing.md 2.3.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

#include "scene/scene_input.h"

namespace hivt::scene {

struct ScenarioFile {
  std::string scenario_id;
  std::string focal_track_id;
  // Agents in order of first appearance; every history has exactly kHistorySteps slots (time
  // steps 0-49, invalid where the file has no row). Roles: category 3 focal, 2 scored, track
  // "AV" the ego vehicle. map_source is left at its default.
  SceneInput scene;
  // Per agent (same index as scene.agents): kFutureSteps slots for time steps 50-109.
  std::vector<std::vector<AgentState>> futures;
  // Per agent: the AV2 object_category (0 fragment, 1 unscored, 2 scored, 3 focal).
  std::vector<int> object_categories;
};

// Fails with INVALID_ARGUMENT naming the file, line and column for a missing column, a short row,
// a value that does not parse, an unknown object type or city, a time step outside 0-109, a
// repeated (track, time step) row or broken quoting; NOT_FOUND when the file cannot be opened.
// Columns are found by header name; others are ignored. Spaces and tabs around a field are not
// part of it.
absl::StatusOr<ScenarioFile> ReadScenarioCsv(const std::filesystem::path& path);

// The same from the file's text; `name` stands for the file in errors.
absl::StatusOr<ScenarioFile> ParseScenarioCsv(absl::string_view text, const std::string& name);

}  // namespace hivt::scene
