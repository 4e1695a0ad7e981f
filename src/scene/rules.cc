#include "scene/rules.h"

namespace hivt::scene {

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

std::vector<int> SelectedAgents(const SceneInput& scene) {
  std::vector<int> selected;
  for (int i = 0; i < static_cast<int>(scene.agents.size()); ++i) {
    const AgentInput& agent = scene.agents[i];
    if (IsForecastable(agent) && SelectionIncludes(scene.predict, agent.role)) {
      selected.push_back(i);
    }
  }
  return selected;
}

}  // namespace hivt::scene
