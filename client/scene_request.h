// Builds hivt.v1 requests from Argoverse 2 scenario files: history = time steps 0-49, the rest
// is ground truth kept on the client for evaluation.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include "geo/city_frame.h"
#include "hivt/v1/prediction_service.pb.h"
#include "scene/scenario_csv.h"
#include "scene/scene_input.h"

namespace hivt::client {

struct SceneRequestOptions {
  v1::MapSource map_source = v1::MAP_SOURCE_AUTO;
  std::optional<std::filesystem::path> map_json;  // inline this AV2 map archive (scene_dir.h)
  // A Lanelet2 map, at most one of: this .osm file inline, or the server's preloaded map of this
  // name (ListRegions).
  std::optional<std::filesystem::path> lanelet2_map;
  std::string lanelet2_name;
  int horizon_steps = 60;
  int num_modes = 6;
  v1::AgentSelection predict_agents = v1::AGENT_SELECTION_ALL;
};

// "all", "scored" or "focal" (the clients' --predict); anything else is all.
v1::AgentSelection AgentSelectionFromName(const std::string& name);

// Agents without any valid history state are left out (they cannot be forecast). NOT_FOUND when a
// map file cannot be read, INVALID_ARGUMENT when both a Lanelet2 file and name are given.
absl::StatusOr<v1::Scene> SceneFromScenario(const scene::ScenarioFile& scenario,
                                            const SceneRequestOptions& options);

// Rewrites `scene`, whose states are in `frame` (its city's or region's), in WGS84 as a caller
// with GPS positions would send it: x longitude and y latitude, headings and velocities along true
// east and north (turned by the grid convergence at each state, velocities on the ground), and city
// and region cleared so that the server finds the region that holds it.
absl::Status SceneToWgs84(const geo::CityFrameParams& frame, v1::Scene* scene);

// Rewrites a forecast answered in WGS84 in `frame` again (points, each agent's heading and its
// scales), for pictures and scoring against the scene's own ground truth.
absl::Status ForecastFromWgs84(const geo::CityFrameParams& frame, v1::SceneForecast* forecast);

// The frame of region `region` as ListRegions states it.
geo::CityFrameParams FrameOfRegion(const v1::Region& region);

// The wire values of the core's city, map source, object type and role.
v1::City CityToProto(scene::City city);
v1::MapSource MapSourceToProto(scene::MapSource source);
v1::ObjectType ObjectTypeToProto(scene::ObjectType type);
v1::AgentRole RoleToProto(scene::AgentRole role);

}  // namespace hivt::client
