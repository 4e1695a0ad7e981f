#include "scene/rules.h"

#include <cmath>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"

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

}  // namespace

bool IsValidNow(const AgentInput& agent) {
  return !agent.history.empty() && agent.history.back().valid;
}

bool IsEgo(const AgentInput& agent) {
  return agent.role == AgentRole::kAv || agent.track_id == "AV";
}

int ReferenceAgentIndex(const SceneInput& scene) {
  const int n = static_cast<int>(scene.agents.size());
  for (int i = 0; i < n; ++i) {
    if (scene.agents[i].role == AgentRole::kFocal) return IsValidNow(scene.agents[i]) ? i : -1;
  }
  for (int i = 0; i < n; ++i) {
    if (IsEgo(scene.agents[i]) && IsValidNow(scene.agents[i])) return i;
  }
  for (int i = 0; i < n; ++i) {
    if (IsValidNow(scene.agents[i])) return i;
  }
  return -1;
}

bool IsForecastType(ObjectType type) {
  return static_cast<int>(type) <= static_cast<int>(ObjectType::kBus);
}

bool IsForecastable(const AgentInput& agent) {
  if (!IsValidNow(agent) || !IsForecastType(agent.object_type)) return false;
  int valid_states = 0;
  for (const AgentState& state : agent.history) valid_states += state.valid ? 1 : 0;
  return valid_states >= 2;
}

bool SelectionIncludes(AgentSelection selection, AgentRole role) {
  switch (selection) {
    case AgentSelection::kAll:
      return true;
    case AgentSelection::kScored:
      return role == AgentRole::kFocal || role == AgentRole::kScored;
    case AgentSelection::kFocal:
      return role == AgentRole::kFocal;
  }
  return false;
}

bool IsSelected(const AgentInput& agent, AgentSelection selection) {
  return IsForecastable(agent) && SelectionIncludes(selection, agent.role);
}

std::vector<int> SelectedAgents(const SceneInput& scene) {
  std::vector<int> selected;
  for (int i = 0; i < static_cast<int>(scene.agents.size()); ++i) {
    if (IsSelected(scene.agents[i], scene.predict)) selected.push_back(i);
  }
  return selected;
}

absl::Status CheckHistory(const AgentInput& agent, const std::string& field) {
  if (static_cast<int>(agent.history.size()) > kHistorySteps) {
    return InvalidArgument(
        ErrorReason::kInvalidHistory, field + ".states",
        absl::StrCat(agent.history.size(), " states, at most ", kHistorySteps, " (5 s at 10 Hz)"));
  }
  for (size_t t = 0; t < agent.history.size(); ++t) {
    if (const BadField bad = CheckState(agent.history[t]); bad.field != nullptr) {
      return InvalidArgument(
          ErrorReason::kInvalidHistory, absl::StrCat(field, ".states[", t, "].", bad.field),
          bad.out_of_range ? absl::StrCat(bad.value, " m is beyond the city frame's bound of |",
                                          bad.field, "| <= ", kMaxCityCoordinateM, " m")
                           : "not finite");
    }
  }
  return absl::OkStatus();
}

}  // namespace hivt::scene
