// Builders for small synthetic scenes: an agent moving in a straight line, a valid scene.
#pragma once

#include <string>

#include "scene/scene_input.h"

namespace hivt::testing {

// `steps` valid states ending now, moving at (vx, vy) m/s from (x0, y0) at the first state.
inline scene::AgentInput StraightAgent(std::string track_id, double x0, double y0, double vx,
                                       double vy, int steps = scene::kHistorySteps,
                                       scene::ObjectType type = scene::ObjectType::kVehicle) {
  scene::AgentInput agent;
  agent.track_id = std::move(track_id);
  agent.object_type = type;
  for (int t = 0; t < steps; ++t) {
    scene::AgentState state;
    state.valid = true;
    state.x_m = x0 + vx * 0.1 * t;
    state.y_m = y0 + vy * 0.1 * t;
    agent.history.push_back(state);
  }
  return agent;
}

// Two vehicles, the first focal: passes ValidateScene.
inline scene::SceneInput ValidScene() {
  scene::SceneInput scene;
  scene.scene_id = "synthetic";
  scene.city = scene::City::kPittsburgh;
  scene.agents.push_back(StraightAgent("focal", 100.0, 200.0, 10.0, 0.0));
  scene.agents.back().role = scene::AgentRole::kFocal;
  scene.agents.push_back(StraightAgent("other", 120.0, 190.0, 0.0, 5.0));
  return scene;
}

}  // namespace hivt::testing
