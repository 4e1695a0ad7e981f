#include "scene_request.h"

#include <fstream>
#include <sstream>

#include <absl/strings/ascii.h>
#include <absl/strings/str_cat.h>

namespace hivt::client {
v1::AgentSelection AgentSelectionFromName(const std::string& name) {
  if (name == "focal") return v1::AGENT_SELECTION_FOCAL;
  if (name == "scored") return v1::AGENT_SELECTION_SCORED;
  return v1::AGENT_SELECTION_ALL;
}

absl::StatusOr<v1::Scene> SceneFromScenario(const scene::ScenarioFile& scenario,
                                            const SceneRequestOptions& options) {
  v1::Scene out;
  out.set_scene_id(scenario.scenario_id);
  out.set_city(CityToProto(scenario.scene.city));
  out.set_map_source(options.map_source);
  out.set_frame(v1::COORDINATE_FRAME_AV2_CITY);
  out.set_horizon_steps(options.horizon_steps);
  out.set_num_modes(options.num_modes);
  out.set_predict_agents(options.predict_agents);
  for (const scene::AgentInput& agent : scenario.scene.agents) {
    bool any_valid = false;
    for (const scene::AgentState& state : agent.history) any_valid = any_valid || state.valid;
    if (!any_valid) continue;
    v1::Agent* agent_out = out.add_agents();
    agent_out->set_track_id(agent.track_id);
    agent_out->set_object_type(ObjectTypeToProto(agent.object_type));
    agent_out->set_role(RoleToProto(agent.role));
    for (const scene::AgentState& state : agent.history) {
      v1::AgentState* state_out = agent_out->add_states();
      state_out->set_valid(state.valid);
      if (!state.valid) continue;
      state_out->set_x(state.x_m);
      state_out->set_y(state.y_m);
      if (state.heading_rad) state_out->set_heading_rad(*state.heading_rad);
      if (state.velocity_x_mps) state_out->set_velocity_x_mps(*state.velocity_x_mps);
      if (state.velocity_y_mps) state_out->set_velocity_y_mps(*state.velocity_y_mps);
    }
  }
  if (options.map_json) {
    std::ifstream in(*options.map_json, std::ios::binary);
    if (!in) return absl::NotFoundError(absl::StrCat(options.map_json->string(), ": cannot open"));
    std::ostringstream bytes;
    bytes << in.rdbuf();
    out.mutable_hd_map()->set_av2_map_json(bytes.str());
  }
  return out;
}

v1::AgentRole RoleToProto(scene::AgentRole role) {
  switch (role) {
    case scene::AgentRole::kFocal:
      return v1::AGENT_ROLE_FOCAL;
    case scene::AgentRole::kScored:
      return v1::AGENT_ROLE_SCORED;
    case scene::AgentRole::kAv:
      return v1::AGENT_ROLE_AV;
    case scene::AgentRole::kOther:
      return v1::AGENT_ROLE_OTHER;
  }
  return v1::AGENT_ROLE_OTHER;
}

v1::ObjectType ObjectTypeToProto(scene::ObjectType type) {
  return static_cast<v1::ObjectType>(static_cast<int>(type) + v1::OBJECT_TYPE_VEHICLE);
}

v1::City CityToProto(scene::City city) {
  return static_cast<v1::City>(static_cast<int>(city) + v1::CITY_AUSTIN);
}

v1::MapSource MapSourceToProto(scene::MapSource source) {
  // By name rather than by a second table: the wire name is MAP_SOURCE_ and the core's name.
  v1::MapSource wire = v1::MAP_SOURCE_UNSPECIFIED;
  v1::MapSource_Parse(
      absl::StrCat("MAP_SOURCE_", absl::AsciiStrToUpper(std::string(scene::MapSourceName(source)))),
      &wire);
  return wire;
}

}  // namespace hivt::client
