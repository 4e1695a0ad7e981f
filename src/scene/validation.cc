#include "scene/validation.h"

#include <cmath>
#include <string_view>
#include <unordered_set>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "scene/rules.h"

namespace hivt::scene {
namespace {

// What is wrong with a valid state: the first field that is not finite or a position beyond
// kMaxCityCoordinateM, or null. Field paths and messages are built only on failure: a request
// holds thousands of states.
struct BadField {
  const char* field = nullptr;
  double value = 0.0;
  bool out_of_range = false;  // finite, but beyond kMaxCityCoordinateM
};

BadField CheckState(const AgentState& state) {
  if (!state.valid) return {};
  if (!std::isfinite(state.x_m)) return {"x", state.x_m};
  if (!std::isfinite(state.y_m)) return {"y", state.y_m};
  if (state.heading_rad && !std::isfinite(*state.heading_rad)) return {"heading_rad", 0.0};
  if (state.velocity_x_mps && !std::isfinite(*state.velocity_x_mps)) return {"velocity_x_mps"};
  if (state.velocity_y_mps && !std::isfinite(*state.velocity_y_mps)) return {"velocity_y_mps"};
  if (std::abs(state.x_m) > kMaxCityCoordinateM) return {"x", state.x_m, true};
  if (std::abs(state.y_m) > kMaxCityCoordinateM) return {"y", state.y_m, true};
  return {};
}

absl::Status ValidateAgent(const AgentInput& agent, const std::string& field,
                           const ValidationLimits& limits) {
  if (agent.track_id.empty()) {
    return InvalidArgument(ErrorReason::kInvalidAgent, field + ".track_id", "empty");
  }
  if (static_cast<int>(agent.track_id.size()) > limits.max_track_id_bytes) {
    return InvalidArgument(ErrorReason::kInvalidAgent, field + ".track_id",
                           absl::StrCat("longer than ", limits.max_track_id_bytes, " bytes"));
  }
  if (static_cast<int>(agent.history.size()) > kHistorySteps) {
    return InvalidArgument(
        ErrorReason::kInvalidHistory, field + ".states",
        absl::StrCat(agent.history.size(), " states, at most ", kHistorySteps, " (5 s at 10 Hz)"));
  }
  bool any_valid = false;
  for (size_t t = 0; t < agent.history.size(); ++t) {
    any_valid = any_valid || agent.history[t].valid;
    if (const BadField bad = CheckState(agent.history[t]); bad.field != nullptr) {
      return InvalidArgument(
          ErrorReason::kInvalidHistory, absl::StrCat(field, ".states[", t, "].", bad.field),
          bad.out_of_range ? absl::StrCat(bad.value, " m is beyond the city frame's bound of |",
                                          bad.field, "| <= ", kMaxCityCoordinateM, " m")
                           : "not finite");
    }
  }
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

absl::Status ValidateScene(const SceneInput& scene, absl::string_view field,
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
