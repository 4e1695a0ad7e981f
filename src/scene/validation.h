// Request validation: every rule a scene must meet before any work is done, each failure an
// INVALID_ARGUMENT naming the field ("scenes[2].agents[14].states[49].x: not finite"). The
// reference-agent and forecast rules are those of scene/rules.h, which preprocessing shares.
#pragma once

#include <vector>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>

#include "scene/rules.h"  // ReferenceAgentIndex, IsForecastable, SelectedAgents
#include "scene/scene_input.h"

namespace hivt::scene {

struct ValidationLimits {
  // A request is one planner cycle, not a bulk job; 15 of the largest bundled scenes (94 agents,
  // all forecast: 1.09 MB of answer each) fit the 16 MiB message limit.
  int max_scenes_per_request = 15;
  int max_agents_per_scene = 256;  // AV2 scenes have < 150 tracks; bounds the O(N²) edges
  int max_track_id_bytes = 64;
  int max_scene_id_bytes = 128;
  absl::Status Validate() const;
};

// Checks what a scene states besides its agents (id length, horizon, modes): a session's open.
absl::Status ValidateSceneSettings(const SceneInput& scene, absl::string_view field,
                                   const ValidationLimits& limits);

// Checks one scene (its settings, then its agents); `field` is its path in the request, e.g.
// "scenes[3]".
absl::Status ValidateScene(const SceneInput& scene, absl::string_view field,
                           const ValidationLimits& limits);

// Checks the scene count, then every scene in order; the first failure is returned.
absl::Status ValidateScenes(const std::vector<SceneInput>& scenes, const ValidationLimits& limits);

}  // namespace hivt::scene
