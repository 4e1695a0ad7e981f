#include "scene_request.h"

#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <vector>

#include <absl/strings/ascii.h>
#include <absl/strings/str_cat.h>
#include <absl/types/span.h>

#include "common/status_macros.h"

namespace hivt::client {
namespace {

absl::StatusOr<std::string> ReadMapFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

}  // namespace

v1::AgentSelection AgentSelectionFromName(const std::string& name) {
  if (name == "focal") return v1::AGENT_SELECTION_FOCAL;
  if (name == "scored") return v1::AGENT_SELECTION_SCORED;
  return v1::AGENT_SELECTION_ALL;
}

absl::StatusOr<v1::Scene> SceneFromScenario(const scene::ScenarioFile& scenario,
                                            const SceneRequestOptions& options) {
  if (options.lanelet2_map && !options.lanelet2_name.empty()) {
    return absl::InvalidArgumentError(
        "a Lanelet2 map is either a file sent inline or a preloaded map's name, not both");
  }
  v1::Scene out;
  out.set_scene_id(scenario.scenario_id);
  if (scenario.scene.city) {
    out.set_city(CityToProto(*scenario.scene.city));
    out.set_frame(v1::COORDINATE_FRAME_AV2_CITY);
  } else {
    out.set_region(scenario.scene.region);
    out.set_frame(v1::COORDINATE_FRAME_REGION);
  }
  out.set_map_source(options.map_source);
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
    HIVT_ASSIGN_OR_RETURN(*out.mutable_hd_map()->mutable_av2_map_json(),
                          ReadMapFile(*options.map_json));
  }
  if (options.lanelet2_map) {
    HIVT_ASSIGN_OR_RETURN(*out.mutable_lanelet2_map()->mutable_osm_xml(),
                          ReadMapFile(*options.lanelet2_map));
  } else if (!options.lanelet2_name.empty()) {
    out.mutable_lanelet2_map()->set_name(options.lanelet2_name);
  }
  return out;
}

absl::Status SceneToWgs84(const geo::CityFrameParams& frame, v1::Scene* scene) {
  HIVT_ASSIGN_OR_RETURN(std::unique_ptr<geo::CityFrame> city_frame, geo::CityFrame::Create(frame));
  std::vector<geo::CityPoint> points;
  for (const v1::Agent& agent : scene->agents()) {
    for (const v1::AgentState& state : agent.states()) {
      if (state.valid()) points.push_back({state.x(), state.y()});
    }
  }
  std::vector<geo::LonLat> wgs84(points.size());
  HIVT_RETURN_IF_ERROR(city_frame->ToWgs84(points, absl::MakeSpan(wgs84)));
  std::vector<geo::CityPoint> again(points.size());
  std::vector<geo::GridFactors> factors(points.size());
  HIVT_RETURN_IF_ERROR(city_frame->ToCity(wgs84, absl::MakeSpan(again), absl::MakeSpan(factors)));
  size_t next = 0;
  for (v1::Agent& agent : *scene->mutable_agents()) {
    for (v1::AgentState& state : *agent.mutable_states()) {
      if (!state.valid()) continue;
      const geo::GridFactors& f = factors[next];
      state.set_x(wgs84[next].lon_deg);
      state.set_y(wgs84[next].lat_deg);
      ++next;
      if (state.has_heading_rad()) state.set_heading_rad(state.heading_rad() - f.convergence_rad);
      if (state.has_velocity_x_mps() || state.has_velocity_y_mps()) {
        const double c = std::cos(-f.convergence_rad) / f.scale;
        const double s = std::sin(-f.convergence_rad) / f.scale;
        const double vx = state.velocity_x_mps();
        const double vy = state.velocity_y_mps();
        state.set_velocity_x_mps(c * vx - s * vy);
        state.set_velocity_y_mps(s * vx + c * vy);
      }
    }
  }
  scene->set_frame(v1::COORDINATE_FRAME_WGS84);
  scene->clear_city();
  scene->clear_region();
  return absl::OkStatus();
}

absl::Status ForecastFromWgs84(const geo::CityFrameParams& frame, v1::SceneForecast* forecast) {
  HIVT_ASSIGN_OR_RETURN(std::unique_ptr<geo::CityFrame> city_frame, geo::CityFrame::Create(frame));
  for (v1::AgentForecast& agent : *forecast->mutable_agents()) {
    std::vector<geo::LonLat> wgs84;
    for (const v1::Trajectory& trajectory : agent.trajectories()) {
      for (const v1::TrajectoryPoint& point : trajectory.points()) {
        wgs84.push_back({point.x(), point.y()});
      }
    }
    if (wgs84.empty()) continue;
    std::vector<geo::CityPoint> points(wgs84.size());
    std::vector<geo::GridFactors> factors(wgs84.size());
    HIVT_RETURN_IF_ERROR(
        city_frame->ToCity(wgs84, absl::MakeSpan(points), absl::MakeSpan(factors)));
    // The heading and scales were given at the agent's position now, which the first point of a
    // forecast lies close to (0.1 s ahead): the factors differ by far less than they matter.
    agent.set_heading_rad(agent.heading_rad() + factors[0].convergence_rad);
    size_t next = 0;
    for (v1::Trajectory& trajectory : *agent.mutable_trajectories()) {
      for (v1::TrajectoryPoint& point : *trajectory.mutable_points()) {
        point.set_x(points[next].x_m);
        point.set_y(points[next].y_m);
        point.set_scale_longitudinal_m(point.scale_longitudinal_m() * factors[0].scale);
        point.set_scale_lateral_m(point.scale_lateral_m() * factors[0].scale);
        ++next;
      }
    }
  }
  return absl::OkStatus();
}

geo::CityFrameParams FrameOfRegion(const v1::Region& region) {
  geo::CityFrameParams frame;
  frame.code = region.name();
  frame.utm_zone = region.frame().utm_zone();
  frame.origin_easting_m = region.frame().origin_easting_m();
  frame.origin_northing_m = region.frame().origin_northing_m();
  frame.origin_lat_deg = region.frame().origin().lat_deg();
  frame.origin_lon_deg = region.frame().origin().lon_deg();
  return frame;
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
