// The scene rules that validation and preprocessing must agree on: which agent defines the scene
// frame, which agents get a forecast, and how far from the city origin a position may lie. Both
// scene::ValidateScene and scene::PreprocessScene decide through these functions only, so a scene
// that passes validation is one that preprocessing accepts.
#pragma once

#include <vector>

#include "scene/scene_input.h"

namespace hivt::scene {

// |x| and |y| of a city-frame position (agent states): an AV2 city frame spans tens of kilometres;
// beyond this a float32 scene-frame coordinate would lose metres, and beyond 3.4e38 turn to inf.
inline constexpr double kMaxCityCoordinateM = 1e6;

// The agent's last state ("now", slot 49) is valid.
bool IsValidNow(const AgentInput& agent);

// The ego vehicle: role kAv, or the track id "AV" as Argoverse 2 files name it.
bool IsEgo(const AgentInput& agent);

// The agent that defines the scene frame (preprocessing.md 2.1): the focal agent, which must be
// valid now (else -1); without one, the first ego vehicle valid now, else the first agent valid
// now; -1 when no agent is valid now. Which agent it is does not change the forecasts (3.4).
int ReferenceAgentIndex(const SceneInput& scene);

// Object types the model forecasts (vehicle, pedestrian, motorcyclist, cyclist, bus).
bool IsForecastType(ObjectType type);

// An agent gets a forecast when it is valid now, has at least two valid states and is of a
// forecast type (vehicle, pedestrian, motorcyclist, cyclist, bus): preprocessing.md section 4.
bool IsForecastable(const AgentInput& agent);

// Whether `selection` asks for an agent of `role` (before IsForecastable).
bool SelectionIncludes(AgentSelection selection, AgentRole role);

// Indices of the agents to forecast under scene.predict, in request order.
std::vector<int> SelectedAgents(const SceneInput& scene);

}  // namespace hivt::scene
