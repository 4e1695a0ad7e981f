#include "scene/validation.h"

#include <string_view>
#include <unordered_set>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "scene/rules.h"

namespace hivt::scene {
namespace {

absl::Status ValidateAgent(const AgentInput& agent, const std::string& field,
                           const ValidationLimits& limits) {
  if (agent.track_id.empty()) {
    return InvalidArgument(ErrorReason::kInvalidAgent, field + ".track_id", "empty");
  }
  if (static_cast<int>(agent.track_id.size()) > limits.max_track_id_bytes) {
    return InvalidArgument(ErrorReason::kInvalidAgent, field + ".track_id",
                           absl::StrCat("longer than ", limits.max_track_id_bytes, " bytes"));
  }
  HIVT_RETURN_IF_ERROR(CheckHistory(agent, field));
  bool any_valid = false;
  for (const AgentState& state : agent.history) any_valid = any_valid || state.valid;
  if (!any_valid) {
    return InvalidArgument(ErrorReason::kInvalidHistory, field + ".states", "no valid state");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidationLimits::Validate() const {
  if (max_scenes_per_request < 1) {
    return absl::InvalidArgumentError("limits.max_scenes_per_request: must be at least 1");
  }
  if (max_agents_per_scene < 1) {
    return absl::InvalidArgumentError("limits.max_agents_per_scene: must be at least 1");
  }
  if (max_track_id_bytes < 1 || max_scene_id_bytes < 1) {
    return absl::InvalidArgumentError("limits: id lengths must be at least 1 byte");
  }
  return absl::OkStatus();
}

absl::Status ValidateSceneSettings(const SceneInput& scene, absl::string_view field,
                                   const ValidationLimits& limits) {
  const std::string prefix(field);
  if (static_cast<int>(scene.scene_id.size()) > limits.max_scene_id_bytes) {
    return InvalidArgument(ErrorReason::kInvalidScene, prefix + ".scene_id",
                           absl::StrCat("longer than ", limits.max_scene_id_bytes, " bytes"));
  }
  if (scene.horizon_steps < 1 || scene.horizon_steps > kFutureSteps) {
    return InvalidArgument(ErrorReason::kInvalidScene, prefix + ".horizon_steps",
                           absl::StrCat(scene.horizon_steps, " is outside 1-", kFutureSteps));
  }
  if (scene.num_modes < 1 || scene.num_modes > kMaxModes) {
    return InvalidArgument(ErrorReason::kInvalidScene, prefix + ".num_modes",
                           absl::StrCat(scene.num_modes, " is outside 1-", kMaxModes));
  }
  return absl::OkStatus();
}

absl::Status ValidateScene(const SceneInput& scene, absl::string_view field,
                           const ValidationLimits& limits) {
  HIVT_RETURN_IF_ERROR(ValidateSceneSettings(scene, field, limits));
  const std::string prefix(field);
  if (scene.agents.empty()) {
    return InvalidArgument(ErrorReason::kInvalidScene, prefix + ".agents", "no agents");
  }
  if (static_cast<int>(scene.agents.size()) > limits.max_agents_per_scene) {
    return InvalidArgument(
        ErrorReason::kInvalidScene, prefix + ".agents",
        absl::StrCat(scene.agents.size(), " agents exceed the limit of ",
                     limits.max_agents_per_scene, " (limits.max_agents_per_scene)"));
  }
  std::unordered_set<std::string_view> track_ids;
  int focal_count = 0;
  for (size_t i = 0; i < scene.agents.size(); ++i) {
    const AgentInput& agent = scene.agents[i];
    const std::string agent_field = absl::StrCat(prefix, ".agents[", i, "]");
    HIVT_RETURN_IF_ERROR(ValidateAgent(agent, agent_field, limits));
    if (!track_ids.insert(agent.track_id).second) {
      return InvalidArgument(ErrorReason::kInvalidAgent, agent_field + ".track_id",
                             absl::StrCat("duplicate track id '", agent.track_id, "'"));
    }
    if (agent.role == AgentRole::kFocal && ++focal_count > 1) {
      return InvalidArgument(ErrorReason::kInvalidAgent, agent_field + ".role",
                             "a second focal agent; at most one per scene");
    }
  }
  if (ReferenceAgentIndex(scene) < 0) {
    return focal_count > 0 ? InvalidArgument(ErrorReason::kInvalidHistory, prefix + ".agents",
                                             "the focal agent is not valid now (its last state)")
                           : InvalidArgument(ErrorReason::kInvalidHistory, prefix + ".agents",
                                             "no agent is valid now (last state)");
  }
  return absl::OkStatus();
}

absl::Status ValidateScenes(const std::vector<SceneInput>& scenes, const ValidationLimits& limits) {
  if (scenes.empty()) {
    return InvalidArgument(ErrorReason::kInvalidRequest, "scenes", "no scenes");
  }
  if (static_cast<int>(scenes.size()) > limits.max_scenes_per_request) {
    return InvalidArgument(
        ErrorReason::kInvalidRequest, "scenes",
        absl::StrCat(scenes.size(), " scenes exceed the limit of ", limits.max_scenes_per_request,
                     " (limits.max_scenes_per_request)"));
  }
  for (size_t i = 0; i < scenes.size(); ++i) {
    absl::Status status = ValidateScene(scenes[i], absl::StrCat("scenes[", i, "]"), limits);
    if (!status.ok()) return status;
  }
  return absl::OkStatus();
}

}  // namespace hivt::scene
