#include "service/proto_convert.h"

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"

namespace hivt::service {
namespace {

absl::StatusOr<scene::ObjectType> ObjectTypeFromProto(v1::ObjectType type,
                                                      const std::string& field) {
  const int value = static_cast<int>(type);
  if (value < v1::OBJECT_TYPE_VEHICLE || value > v1::OBJECT_TYPE_UNKNOWN) {
    return InvalidArgument(
        ErrorReason::kInvalidAgent, field,
        absl::StrCat("unknown object type ", value, " (one of the ten AV2 types is required)"));
  }
  return static_cast<scene::ObjectType>(value - v1::OBJECT_TYPE_VEHICLE);
}

absl::StatusOr<scene::AgentRole> RoleFromProto(v1::AgentRole role, const std::string& field) {
  switch (role) {
    case v1::AGENT_ROLE_UNSPECIFIED:
    case v1::AGENT_ROLE_OTHER:
      return scene::AgentRole::kOther;
    case v1::AGENT_ROLE_FOCAL:
      return scene::AgentRole::kFocal;
    case v1::AGENT_ROLE_SCORED:
      return scene::AgentRole::kScored;
    case v1::AGENT_ROLE_AV:
      return scene::AgentRole::kAv;
    default:
      return InvalidArgument(ErrorReason::kInvalidAgent, field,
                             absl::StrCat("unknown role ", static_cast<int>(role)));
  }
}

absl::StatusOr<scene::MapSource> MapSourceFromProto(v1::MapSource source,
                                                    const std::string& field) {
  switch (source) {
    case v1::MAP_SOURCE_UNSPECIFIED:
    case v1::MAP_SOURCE_AUTO:
      return scene::MapSource::kAuto;
    case v1::MAP_SOURCE_HD:
      return scene::MapSource::kHd;
    case v1::MAP_SOURCE_OSM:
      return scene::MapSource::kOsm;
    case v1::MAP_SOURCE_NONE:
      return scene::MapSource::kNone;
    case v1::MAP_SOURCE_LANELET2:
      return scene::MapSource::kLanelet2;
    default:
      return InvalidArgument(ErrorReason::kInvalidScene, field,
                             absl::StrCat("unknown map source ", static_cast<int>(source)));
  }
}

absl::StatusOr<scene::AgentSelection> SelectionFromProto(v1::AgentSelection selection,
                                                         const std::string& field) {
  switch (selection) {
    case v1::AGENT_SELECTION_UNSPECIFIED:
    case v1::AGENT_SELECTION_ALL:
      return scene::AgentSelection::kAll;
    case v1::AGENT_SELECTION_SCORED:
      return scene::AgentSelection::kScored;
    case v1::AGENT_SELECTION_FOCAL:
      return scene::AgentSelection::kFocal;
    default:
      return InvalidArgument(ErrorReason::kInvalidScene, field,
                             absl::StrCat("unknown agent selection ", static_cast<int>(selection)));
  }
}

absl::StatusOr<scene::SceneInput> SceneFromProto(const v1::Scene& in, const std::string& field,
                                                 map::RegionDirectory* regions,
                                                 ResponseFrame* frame) {
  CallerFrame caller;
  HIVT_ASSIGN_OR_RETURN(scene::SceneInput out, SceneSettingsFromProto(in, field, &caller));
  out.agents.reserve(in.agents_size());
  for (int i = 0; i < in.agents_size(); ++i) {
    const v1::Agent& agent_in = in.agents(i);
    const std::string agent_field = absl::StrCat(field, ".agents[", i, "]");
    scene::AgentInput agent;
    agent.track_id = agent_in.track_id();
    auto type = ObjectTypeFromProto(agent_in.object_type(), agent_field + ".object_type");
    if (!type.ok()) return type.status();
    agent.object_type = *type;
    auto role = RoleFromProto(agent_in.role(), agent_field + ".role");
    if (!role.ok()) return role.status();
    agent.role = *role;
    agent.history.reserve(agent_in.states_size());
    for (const v1::AgentState& state_in : agent_in.states()) {
      scene::AgentState state;
      state.valid = state_in.valid();
      state.x_m = state_in.x();
      state.y_m = state_in.y();
      if (state_in.has_heading_rad()) state.heading_rad = state_in.heading_rad();
      if (state_in.has_velocity_x_mps()) state.velocity_x_mps = state_in.velocity_x_mps();
      if (state_in.has_velocity_y_mps()) state.velocity_y_mps = state_in.velocity_y_mps();
      agent.history.push_back(state);
    }
    out.agents.push_back(std::move(agent));
  }
  HIVT_RETURN_IF_ERROR(SceneToCoreFrame(field, caller, regions, &out, frame));
  return out;
}

}  // namespace

absl::StatusOr<scene::SceneInput> SceneSettingsFromProto(const v1::Scene& in,
                                                         const std::string& field,
                                                         CallerFrame* caller) {
  scene::SceneInput out;
  out.scene_id = in.scene_id();
  HIVT_ASSIGN_OR_RETURN(*caller, CallerFrameFromProto(in, field));
  if (in.city() != v1::CITY_UNSPECIFIED) {
    HIVT_ASSIGN_OR_RETURN(out.city, CityFromProto(in.city(), field + ".city"));
  }
  if (!in.region().empty()) {
    if (absl::Status name = map::ValidateRegionName(in.region(), field + ".region"); !name.ok()) {
      return MakeError(absl::StatusCode::kInvalidArgument, ErrorReason::kInvalidScene,
                       name.message());
    }
    if (out.city && in.region() != scene::CityCode(*out.city)) {
      return InvalidArgument(
          ErrorReason::kInvalidScene, field + ".region",
          absl::StrCat("\"", in.region(), "\" is not the region of city ",
                       std::string(scene::CityCode(*out.city)), "; give one of the two"));
    }
    out.region = in.region();
  }
  if (caller->kind == CallerFrame::Kind::kAv2City && !out.city) {
    return InvalidArgument(ErrorReason::kInvalidScene, field + ".city",
                           "required for the AV2_CITY frame (one of the six AV2 cities); name a "
                           "region or send WGS84 for places elsewhere");
  }
  if (caller->kind == CallerFrame::Kind::kRegion && out.region.empty() && !out.city) {
    return InvalidArgument(ErrorReason::kInvalidScene, field + ".region",
                           "required for the REGION frame (a region of ListRegions)");
  }
  HIVT_ASSIGN_OR_RETURN(out.map_source, MapSourceFromProto(in.map_source(), field + ".map_source"));
  HIVT_ASSIGN_OR_RETURN(out.predict,
                        SelectionFromProto(in.predict_agents(), field + ".predict_agents"));
  out.horizon_steps = in.horizon_steps() == 0 ? scene::kFutureSteps : in.horizon_steps();
  out.num_modes = in.num_modes() == 0 ? scene::kMaxModes : in.num_modes();
  if (in.has_hd_map()) {
    out.hd_map_json = in.hd_map().av2_map_json();
    out.hd_map_id = in.hd_map().log_map_id();
    out.hd_map_content_id = in.hd_map().content_id();
  }
  if (in.has_lanelet2_map()) {
    const v1::Lanelet2Map& lanelet2 = in.lanelet2_map();
    out.lanelet2_xml = lanelet2.osm_xml();
    out.lanelet2_name = lanelet2.name();
    out.lanelet2_content_id = lanelet2.content_id();
    if (lanelet2.source_case() == v1::Lanelet2Map::SOURCE_NOT_SET) {
      return InvalidArgument(ErrorReason::kInvalidMap, field + ".lanelet2_map",
                             "set but empty: give osm_xml, name or content_id");
    }
  }
  if (out.map_source == scene::MapSource::kLanelet2 && !in.has_lanelet2_map()) {
    return InvalidArgument(ErrorReason::kInvalidMap, field + ".lanelet2_map",
                           "required for MAP_SOURCE_LANELET2 (osm_xml, name or content_id)");
  }
  return out;
}

absl::StatusOr<scene::TrackedFrame> FromProto(const v1::SessionFrame& in,
                                              const std::string& field) {
  scene::TrackedFrame out;
  out.timestamp_ns = in.timestamp_ns();
  out.objects.reserve(in.objects_size());
  for (int i = 0; i < in.objects_size(); ++i) {
    const v1::TrackedObject& object_in = in.objects(i);
    const std::string object_field = absl::StrCat(field, ".objects[", i, "]");
    scene::TrackedObject object;
    object.track_id = object_in.track_id();
    HIVT_ASSIGN_OR_RETURN(object.object_type, ObjectTypeFromProto(object_in.object_type(),
                                                                  object_field + ".object_type"));
    if (object_in.role() != v1::AGENT_ROLE_UNSPECIFIED) {
      HIVT_ASSIGN_OR_RETURN(object.role, RoleFromProto(object_in.role(), object_field + ".role"));
    }
    object.x_m = object_in.x();
    object.y_m = object_in.y();
    if (object_in.has_heading_rad()) object.heading_rad = object_in.heading_rad();
    if (object_in.has_velocity_x_mps()) object.velocity_x_mps = object_in.velocity_x_mps();
    if (object_in.has_velocity_y_mps()) object.velocity_y_mps = object_in.velocity_y_mps();
    out.objects.push_back(std::move(object));
  }
  return out;
}

std::vector<scene::AgentForecast> AgentForecastsFromProto(const v1::SceneForecast& in) {
  std::vector<scene::AgentForecast> agents;
  agents.reserve(in.agents_size());
  for (const v1::AgentForecast& agent_in : in.agents()) {
    scene::AgentForecast agent;
    agent.track_id = agent_in.track_id();
    agent.heading_rad = agent_in.heading_rad();
    for (const v1::Trajectory& trajectory : agent_in.trajectories()) {
      scene::ForecastMode mode;
      mode.probability = trajectory.probability();
      mode.mode_id = trajectory.mode_id();
      for (const v1::TrajectoryPoint& point : trajectory.points()) {
        mode.points_m.push_back({point.x(), point.y()});
        mode.scales_m.push_back({point.scale_longitudinal_m(), point.scale_lateral_m()});
      }
      agent.modes.push_back(std::move(mode));
    }
    agents.push_back(std::move(agent));
  }
  return agents;
}

absl::StatusOr<std::vector<scene::SceneInput>> FromProto(const v1::PredictRequest& request,
                                                         map::RegionDirectory* regions,
                                                         std::vector<ResponseFrame>* frames) {
  std::vector<scene::SceneInput> scenes;
  scenes.reserve(request.scenes_size());
  std::vector<ResponseFrame> scene_frames(request.scenes_size());
  for (int i = 0; i < request.scenes_size(); ++i) {
    auto scene = SceneFromProto(request.scenes(i), absl::StrCat("scenes[", i, "]"), regions,
                                &scene_frames[static_cast<size_t>(i)]);
    if (!scene.ok()) return scene.status();
    scenes.push_back(*std::move(scene));
  }
  if (frames != nullptr) *frames = std::move(scene_frames);
  return scenes;
}

v1::MapSource ToProto(scene::MapSource source) {
  switch (source) {
    case scene::MapSource::kHd:
      return v1::MAP_SOURCE_HD;
    case scene::MapSource::kOsm:
      return v1::MAP_SOURCE_OSM;
    case scene::MapSource::kNone:
      return v1::MAP_SOURCE_NONE;
    case scene::MapSource::kAuto:
      return v1::MAP_SOURCE_AUTO;
    case scene::MapSource::kLanelet2:
      return v1::MAP_SOURCE_LANELET2;
  }
  return v1::MAP_SOURCE_UNSPECIFIED;
}

void ToProto(const scene::SceneForecast& forecast, v1::SceneForecast* out) {
  out->set_scene_id(forecast.scene_id);
  out->set_map_source_used(ToProto(forecast.map_source_used));
  out->set_fallback(forecast.fallback);
  out->set_fallback_reason(forecast.fallback_reason);
  out->set_map_version(forecast.map_version);
  if (forecast.map.source != scene::MapSource::kNone) {
    v1::MapUsed* map = out->mutable_map();
    map->set_source(ToProto(forecast.map.source));
    map->set_name(forecast.map.name);
    map->set_version(forecast.map.version);
    map->set_content_id(forecast.map.content_id);
  }
  if (!forecast.model.name.empty()) {
    v1::ModelRef* model = out->mutable_model();
    model->set_name(forecast.model.name);
    model->set_version(forecast.model.version);
    model->set_trained(forecast.model.trained);
  }
  for (const scene::AgentForecast& agent : forecast.agents) {
    v1::AgentForecast* agent_out = out->add_agents();
    agent_out->set_track_id(agent.track_id);
    agent_out->set_heading_rad(agent.heading_rad);
    for (const scene::ForecastMode& mode : agent.modes) {
      v1::Trajectory* trajectory = agent_out->add_trajectories();
      trajectory->set_probability(mode.probability);
      trajectory->set_mode_id(mode.mode_id);
      for (size_t k = 0; k < mode.points_m.size(); ++k) {
        v1::TrajectoryPoint* point = trajectory->add_points();
        point->set_x(mode.points_m[k][0]);
        point->set_y(mode.points_m[k][1]);
        point->set_scale_longitudinal_m(mode.scales_m[k][0]);
        point->set_scale_lateral_m(mode.scales_m[k][1]);
      }
    }
  }
  for (const std::string& track_id : forecast.not_forecast_track_ids) {
    out->add_not_forecast_track_ids(track_id);
  }
  v1::StageTimings* timings = out->mutable_timings();
  timings->set_validate_seconds(forecast.timings.validate_s);
  timings->set_map_lookup_seconds(forecast.timings.map_lookup_s);
  timings->set_preprocess_seconds(forecast.timings.preprocess_s);
  timings->set_queue_seconds(forecast.timings.queue_s);
  timings->set_model_seconds(forecast.timings.model_s);
  timings->set_postprocess_seconds(forecast.timings.postprocess_s);
  timings->set_total_seconds(forecast.timings.total_s);
}

absl::Status ToProto(const scene::SceneForecast& forecast, const ResponseFrame& frame,
                     v1::SceneForecast* out) {
  ToProto(forecast, out);
  if (out->has_map()) out->mutable_map()->set_region(frame.region);
  return ForecastToCallerFrame(frame, out);
}

void ToProto(const serving::PredictorInfo& info, bool is_default, v1::ModelInfo* out) {
  out->set_name(info.name);
  out->set_version(info.version);
  out->set_kind(info.kind);
  out->set_device(info.device);
  out->set_trained(info.trained);
  for (const auto& [key, value] : info.config) (*out->mutable_config())[key] = value;
  for (const auto& [key, value] : info.preprocessing) (*out->mutable_preprocessing())[key] = value;
  out->set_weights_path(info.weights_path);
  out->set_weights_sha256(info.weights_sha256);
  out->set_is_default(is_default);
  for (const scene::MapSource source : info.map_sources) out->add_map_sources(ToProto(source));
}

absl::StatusOr<scene::City> CityFromProto(v1::City city, const std::string& field) {
  switch (city) {
    case v1::CITY_AUSTIN:
      return scene::City::kAustin;
    case v1::CITY_DEARBORN:
      return scene::City::kDearborn;
    case v1::CITY_MIAMI:
      return scene::City::kMiami;
    case v1::CITY_PALO_ALTO:
      return scene::City::kPaloAlto;
    case v1::CITY_PITTSBURGH:
      return scene::City::kPittsburgh;
    case v1::CITY_WASHINGTON_DC:
      return scene::City::kWashingtonDc;
    default:
      return InvalidArgument(ErrorReason::kInvalidScene, field,
                             absl::StrCat("unknown city ", static_cast<int>(city),
                                          " (one of the six AV2 cities is required)"));
  }
}

v1::City ToProto(scene::City city) {
  // The wire enum is the core's, shifted by UNSPECIFIED = 0 (both in AV2 order).
  return static_cast<v1::City>(static_cast<int>(city) + 1);
}

void ToProto(const map::RegionStatus& status, v1::MapSource source, v1::Region* out) {
  out->set_name(status.name);
  std::optional<scene::City> city = scene::CityFromCodeOrName(status.name);
  if (source == v1::MAP_SOURCE_OSM && city) {
    out->set_city(ToProto(*city));
  }
  v1::UtmFrame* frame = out->mutable_frame();
  frame->set_utm_zone(status.frame.utm_zone);
  frame->set_origin_easting_m(status.frame.origin_easting_m);
  frame->set_origin_northing_m(status.frame.origin_northing_m);
  frame->mutable_origin()->set_lon_deg(status.frame.origin_lon_deg);
  frame->mutable_origin()->set_lat_deg(status.frame.origin_lat_deg);
  if (status.area) {
    v1::LonLatBox* box = out->mutable_bbox();
    box->set_min_lon_deg(status.area->box.min_lon_deg);
    box->set_min_lat_deg(status.area->box.min_lat_deg);
    box->set_max_lon_deg(status.area->box.max_lon_deg);
    box->set_max_lat_deg(status.area->box.max_lat_deg);
    for (const geo::LonLat& point : status.area->polygon) {
      v1::LonLat* vertex = out->add_polygon();
      vertex->set_lon_deg(point.lon_deg);
      vertex->set_lat_deg(point.lat_deg);
    }
  }
  out->set_source(source);
  switch (status.state) {
    case map::RegionState::kAbsent:
      out->set_state(v1::REGION_STATE_ABSENT);
      break;
    case map::RegionState::kLoading:
      out->set_state(v1::REGION_STATE_LOADING);
      break;
    case map::RegionState::kReady:
      out->set_state(v1::REGION_STATE_READY);
      break;
    case map::RegionState::kFailed:
      out->set_state(v1::REGION_STATE_FAILED);
      break;
  }
  out->set_reason(status.reason);
  out->set_lane_segments(status.lane_segments);
  out->set_resident_bytes(status.resident_bytes);
  out->set_source_path(status.source_path.string());
  out->set_source_sha256(status.source_sha256);
  out->set_version(status.version);
  out->set_tiles_total(status.tiles_total);
  out->set_tiles_mapped(status.tiles_mapped);
}

}  // namespace hivt::service
