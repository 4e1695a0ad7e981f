// Small PredictRequests for the service tests.
#pragma once

#include "hivt/v1/prediction_service.pb.h"

namespace hivt::service {

// One Pittsburgh scene "s" with one focal agent "a" of `type`, valid at three steps at
// (t, 2t) m.
inline v1::PredictRequest OneAgentRequest(v1::ObjectType type = v1::OBJECT_TYPE_VEHICLE) {
  v1::PredictRequest request;
  v1::Scene* scene = request.add_scenes();
  scene->set_scene_id("s");
  scene->set_city(v1::CITY_PITTSBURGH);
  v1::Agent* agent = scene->add_agents();
  agent->set_track_id("a");
  agent->set_object_type(type);
  agent->set_role(v1::AGENT_ROLE_FOCAL);
  for (int t = 0; t < 3; ++t) {
    v1::AgentState* state = agent->add_states();
    state->set_valid(true);
    state->set_x(t);
    state->set_y(2 * t);
  }
  return request;
}

}  // namespace hivt::service
