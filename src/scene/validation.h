// Request validation: every rule a scene must meet before any work is done, each failure an
// INVALID_ARGUMENT naming the field ("scenes[2].agents[14].states[49].x: not finite").
#pragma once

#include <vector>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>

#include "scene/scene_input.h"

namespace hivt::scene {

struct ValidationLimits {
  int max_scenes_per_request = 64;  // a request is one planner cycle, not a bulk job
  int max_agents_per_scene = 256;   // AV2 scenes have < 150 tracks; bounds the O(N²) edges
  int max_track_id_bytes = 64;
  int max_scene_id_bytes = 128;
  absl::Status Validate() const;
};

// Checks one scene; `field` is its path in the request, e.g. "scenes[3]".
absl::Status ValidateScene(const SceneInput& scene, absl::string_view field,
                           const ValidationLimits& limits);

// Checks the scene count, then every scene in order; the first failure is returned.
absl::Status ValidateScenes(const std::vector<SceneInput>& scenes, const ValidationLimits& limits);

// The agent that defines the scene frame: the focal agent, else the ego vehicle, else the first
// agent valid now. -1 when none qualifies (ValidateScene rejects such scenes).
int ReferenceAgentIndex(const SceneInput& scene);

// An agent gets a forecast when it is valid now, has at least two valid states and is of a
// forecast type (vehicle, pedestrian, motorcyclist, cyclist, bus): preprocessing.md section 4.
bool IsForecastable(const AgentInput& agent);

// Indices of the agents to forecast under scene.predict, in request order.
std::vector<int> SelectedAgents(const SceneInput& scene);

}  // namespace hivt::scene
