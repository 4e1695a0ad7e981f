// The scene rules that validation, preprocessing, decoding and the constant-velocity baseline
// must agree on: which agent defines the scene frame, which agents get a forecast, which states
// the model can read and how far from the city origin a position may lie. Each of them decides
// through these functions only, so a scene that passes validation is one that preprocessing
// accepts, and every predictor answers the same agents.
#pragma once

#include <string>
#include <vector>

#include <absl/status/status.h>

#include "scene/scene_input.h"

namespace hivt::scene {

// |x| and |y| of a city-frame position (agent states): an AV2 city frame spans tens of kilometres;
// beyond this a float32 scene-frame coordinate would lose metres, and beyond 3.4e38 turn to inf.
inline constexpr double kMaxCityCoordinateM = 1e6;

// The agent's last state ("now", slot kNowStep) is valid.
bool IsValidNow(const AgentInput& agent);

// The ego vehicle: role kAv, or the track id "AV" as Argoverse 2 files name it.
bool IsEgo(const AgentInput& agent);

// The agent that defines the scene frame (docs/spec/preprocessing.md 2.1): the focal agent, which
// must be valid now (else -1); without one, the first ego vehicle valid now, else the first agent
// valid now; -1 when no agent is valid now. Which agent it is does not change the forecasts (3.4).
int ReferenceAgentIndex(const SceneInput& scene);

// Object types the model forecasts (vehicle, pedestrian, motorcyclist, cyclist, bus).
bool IsForecastType(ObjectType type);

// An agent gets a forecast when it is valid now, has at least two valid states and is of a
// forecast type (vehicle, pedestrian, motorcyclist, cyclist, bus): docs/spec/preprocessing.md
// section 4.
bool IsForecastable(const AgentInput& agent);

// Whether `selection` asks for an agent of `role` (before IsForecastable).
bool SelectionIncludes(AgentSelection selection, AgentRole role);

// The agent is answered with a forecast: forecastable, and of a role `selection` asks for.
bool IsSelected(const AgentInput& agent, AgentSelection selection);

// Indices of the agents to forecast under scene.predict (IsSelected), in request order.
std::vector<int> SelectedAgents(const SceneInput& scene);

// The agent's states as the model can read them: at most kHistorySteps, and in every valid state
// finite numbers and a position within kMaxCityCoordinateM. Otherwise INVALID_ARGUMENT
// (invalid_history) naming the first bad field below `field`, the agent's path ("agents[3]").
absl::Status CheckHistory(const AgentInput& agent, const std::string& field);

}  // namespace hivt::scene
