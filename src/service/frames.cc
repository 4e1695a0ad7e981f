#include "service/frames.h"

#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "geo/enu_frame.h"
#include "geo/mgrs.h"
#include "geo/utm_frame.h"
#include "scene/rules.h"

namespace hivt::service {
namespace {

// Frames a thread keeps before it starts its set over: callers outside every region get frames
// made around their position, one per kilometre square, so the set must not grow without bound.
constexpr size_t kMaxFramesPerThread = 64;
constexpr double kMetresPerDegreeLatitude = 111'320.0;

// Where a converted point came from: agent and state index.
struct StateRef {
  int agent = 0;
  int state = 0;
};

std::string StatePath(const std::string& field, StateRef ref) {
  return absl::StrCat(field, ".agents[", ref.agent, "].states[", ref.state, "]");
}

absl::Status CheckFinite(const std::string& path, const scene::AgentState& state) {
  if (!std::isfinite(state.x_m)) {
    return InvalidArgument(ErrorReason::kInvalidHistory, path + ".x", "not finite");
  }
  if (!std::isfinite(state.y_m)) {
    return InvalidArgument(ErrorReason::kInvalidHistory, path + ".y", "not finite");
  }
  return absl::OkStatus();
}

absl::Status CheckLonLat(const std::string& path, const scene::AgentState& state) {
  if (std::abs(state.x_m) > 180.0) {
    return InvalidArgument(ErrorReason::kInvalidHistory, path + ".x",
                           absl::StrCat("longitude ", state.x_m,
                                        " outside [-180, 180] (WGS84 scene: x is longitude, "
                                        "degrees)"));
  }
  if (std::abs(state.y_m) > 90.0) {
    return InvalidArgument(ErrorReason::kInvalidHistory, path + ".y",
                           absl::StrCat("latitude ", state.y_m,
                                        " outside [-90, 90] (WGS84 scene: y is latitude, "
                                        "degrees)"));
  }
  return absl::OkStatus();
}

absl::Status CheckOrigin(const geo::LonLat& origin, const std::string& field) {
  if (!std::isfinite(origin.lon_deg) || !std::isfinite(origin.lat_deg) ||
      std::abs(origin.lon_deg) > 180.0 || std::abs(origin.lat_deg) > 90.0) {
    return InvalidArgument(ErrorReason::kInvalidScene, field,
                           absl::StrCat("lon ", origin.lon_deg, ", lat ", origin.lat_deg,
                                        " is not a WGS84 position (lon in [-180, 180], lat in "
                                        "[-90, 90], degrees)"));
  }
  return absl::OkStatus();
}

template <typename Frame, typename Make>
absl::StatusOr<Frame*> ThreadFrame(std::map<std::string, std::unique_ptr<Frame>>& frames,
                                   const std::string& key, Make make) {
  auto it = frames.find(key);
  if (it != frames.end()) return it->second.get();
  if (frames.size() >= kMaxFramesPerThread) frames.clear();
  HIVT_ASSIGN_OR_RETURN(std::unique_ptr<Frame> frame, make());
  return frames.emplace(key, std::move(frame)).first->second.get();
}

absl::StatusOr<geo::EnuFrame*> ThreadEnuFrame(const geo::LonLat& origin) {
  thread_local std::map<std::string, std::unique_ptr<geo::EnuFrame>> frames;
  return ThreadFrame(frames, absl::StrFormat("%a|%a", origin.lon_deg, origin.lat_deg),
                     [&origin] { return geo::EnuFrame::Create(origin); });
}

// Turns a direction of `state` by `turn`: a heading gains the angle, a velocity rotates and
// stretches. A missing velocity component means 0 m/s (as the core reads it); a non-finite value
// is left for validation to name.
void TurnState(const FrameTurn& turn, scene::AgentState* state) {
  if (state->heading_rad && std::isfinite(*state->heading_rad)) {
    *state->heading_rad += turn.angle_rad;
  }
  if (!state->velocity_x_mps && !state->velocity_y_mps) return;
  const double vx = state->velocity_x_mps.value_or(0.0);
  const double vy = state->velocity_y_mps.value_or(0.0);
  if (!std::isfinite(vx) || !std::isfinite(vy)) return;
  const double c = std::cos(turn.angle_rad) * turn.scale;
  const double s = std::sin(turn.angle_rad) * turn.scale;
  state->velocity_x_mps = c * vx - s * vy;
  state->velocity_y_mps = s * vx + c * vy;
}

// How a tangent plane's directions at one point lie on the ground (ENU there): the inverse of
// the plane images of true east and north. A single angle would leave the plane's shear, up to
// 1.2e-6 rad at 10 km (geo/enu_frame.h); the full map turns every direction exactly.
struct PlaneToGround {
  double east_x = 1.0, east_y = 0.0, north_x = 0.0, north_y = 1.0;
  std::array<double, 2> Apply(double x, double y) const {
    return {east_x * x + east_y * y, north_x * x + north_y * y};
  }
};

PlaneToGround InverseOf(const geo::EnuPlaneAxes& axes) {
  const double det = axes.true_east.east_m * axes.true_north.north_m -
                     axes.true_north.east_m * axes.true_east.north_m;
  return PlaneToGround{axes.true_north.north_m / det, -axes.true_north.east_m / det,
                       -axes.true_east.north_m / det, axes.true_east.east_m / det};
}

// A plane state's heading and velocity on the ground, in place; as TurnState for what is missing
// or not finite.
void PlaneStateToGround(const PlaneToGround& map, scene::AgentState* state) {
  if (state->heading_rad && std::isfinite(*state->heading_rad)) {
    const std::array<double, 2> d =
        map.Apply(std::cos(*state->heading_rad), std::sin(*state->heading_rad));
    *state->heading_rad = std::atan2(d[1], d[0]);
  }
  if (!state->velocity_x_mps && !state->velocity_y_mps) return;
  const double vx = state->velocity_x_mps.value_or(0.0);
  const double vy = state->velocity_y_mps.value_or(0.0);
  if (!std::isfinite(vx) || !std::isfinite(vy)) return;
  const std::array<double, 2> v = map.Apply(vx, vy);
  state->velocity_x_mps = v[0];
  state->velocity_y_mps = v[1];
}

// The one turn that takes a plane state's direction (its heading, else its velocity's, else
// the plane's +x) where `map` and then `core` take it: a LOCAL_ENU agent's turn_now, whose scale
// the forecast's scales take (ForecastToCallerFrame puts its heading on the plane exactly).
FrameTurn TurnAlong(const scene::AgentState& plane_state, const PlaneToGround& map,
                    const FrameTurn& core) {
  double angle_rad = 0.0;
  const double vx = plane_state.velocity_x_mps.value_or(0.0);
  const double vy = plane_state.velocity_y_mps.value_or(0.0);
  if (plane_state.heading_rad && std::isfinite(*plane_state.heading_rad)) {
    angle_rad = *plane_state.heading_rad;
  } else if (std::isfinite(vx) && std::isfinite(vy) && (vx != 0.0 || vy != 0.0)) {
    angle_rad = std::atan2(vy, vx);
  }
  const std::array<double, 2> d = map.Apply(std::cos(angle_rad), std::sin(angle_rad));
  return FrameTurn{core.angle_rad + std::remainder(std::atan2(d[1], d[0]) - angle_rad, 2 * M_PI),
                   core.scale * std::hypot(d[0], d[1])};
}

// A LOCAL_UTM frame on the core frame's own zone: a translation, exact, with no turn.
bool SameGrid(const CallerFrame& caller, const geo::CityFrameParams& core) {
  return caller.kind == CallerFrame::Kind::kLocalUtm && caller.utm->utm_zone == core.utm_zone;
}

// The caller's points in WGS84, with the angle from the caller's +x to true east and the caller's
// metres per ground metre at each (`turns`, negated into the caller -> ENU turn); for a tangent
// plane, whose directions no single angle turns exactly, `plane` instead (and identity turns).
absl::Status CallerToWgs84(const CallerFrame& caller, const std::string& field,
                           const std::vector<StateRef>& refs,
                           const std::vector<geo::LonLat>& points, std::vector<geo::LonLat>* wgs84,
                           std::vector<FrameTurn>* turns, std::vector<PlaneToGround>* plane) {
  turns->assign(points.size(), FrameTurn{});
  plane->clear();
  switch (caller.kind) {
    case CallerFrame::Kind::kAv2City:
    case CallerFrame::Kind::kRegion:
    case CallerFrame::Kind::kWgs84:
      *wgs84 = points;
      return absl::OkStatus();
    case CallerFrame::Kind::kLocalEnu: {
      std::vector<geo::EnuPoint> enu(points.size());
      for (size_t i = 0; i < points.size(); ++i) {
        enu[i] = geo::EnuPoint{points[i].lon_deg, points[i].lat_deg};
        if (absl::Status near = geo::ValidateEnuDistance(enu[i]); !near.ok()) {
          return InvalidArgument(ErrorReason::kInvalidHistory, StatePath(field, refs[i]),
                                 absl::StrCat(near.message(), " (LOCAL_ENU: use LOCAL_UTM)"));
        }
      }
      HIVT_ASSIGN_OR_RETURN(geo::EnuFrame * frame, ThreadEnuFrame(caller.enu_origin));
      wgs84->resize(points.size());
      HIVT_RETURN_IF_ERROR(frame->ToWgs84(enu, absl::MakeSpan(*wgs84)));
      plane->resize(points.size());
      for (size_t i = 0; i < points.size(); ++i) {
        (*plane)[i] = InverseOf(frame->AxesAt((*wgs84)[i]));
      }
      return absl::OkStatus();
    }
    case CallerFrame::Kind::kLocalUtm: {
      HIVT_ASSIGN_OR_RETURN(geo::CityFrame * frame, ThreadCityFrame(*caller.utm));
      std::vector<geo::CityPoint> grid(points.size());
      for (size_t i = 0; i < points.size(); ++i) {
        grid[i] = geo::CityPoint{points[i].lon_deg, points[i].lat_deg};
      }
      wgs84->resize(points.size());
      HIVT_RETURN_IF_ERROR(frame->ToWgs84(grid, absl::MakeSpan(*wgs84)));
      std::vector<geo::GridFactors> factors(points.size());
      HIVT_RETURN_IF_ERROR(frame->ToCity(*wgs84, absl::MakeSpan(grid), absl::MakeSpan(factors)));
      for (size_t i = 0; i < points.size(); ++i) {
        (*turns)[i] = FrameTurn{-factors[i].convergence_rad, 1.0 / factors[i].scale};
      }
      return absl::OkStatus();
    }
  }
  return absl::OkStatus();
}

// The scene's region and core frame: its city's, else its named region's, else the smallest
// region holding `reference` (a WGS84 position), else a frame made around it.
absl::Status SettleRegion(const std::string& field, const std::optional<geo::LonLat>& reference,
                          map::RegionDirectory* regions, scene::SceneInput* scene,
                          ResponseFrame* frame) {
  if (scene->city) {
    HIVT_ASSIGN_OR_RETURN(frame->core, geo::FindAv2CityFrame(scene::CityCode(*scene->city)));
    scene->region = std::string(scene::CityCode(*scene->city));
    frame->resolution = RegionResolution::kCity;
  } else if (!scene->region.empty()) {
    std::optional<geo::CityFrameParams> named =
        regions != nullptr ? regions->Frame(scene->region) : std::nullopt;
    if (named) {
      frame->core = *named;
    } else if (absl::StatusOr<geo::CityFrameParams> av2 = geo::FindAv2CityFrame(scene->region);
               av2.ok()) {
      frame->core = *av2;  // an AV2 city without an OSM region still has its frame
    } else {
      return InvalidArgument(
          ErrorReason::kInvalidScene, field + ".region",
          absl::StrCat("no region named \"", scene->region, "\" is configured (see ListRegions)"));
    }
    scene->city = scene::CityFromCodeOrName(scene->region);
    frame->resolution = RegionResolution::kNamed;
  } else if (reference) {
    std::optional<std::string> found =
        regions != nullptr ? regions->Find(*reference) : std::nullopt;
    std::optional<geo::CityFrameParams> found_frame = found ? regions->Frame(*found) : std::nullopt;
    if (found_frame) {
      frame->core = *found_frame;
      scene->region = *found;
      scene->city = scene::CityFromCodeOrName(*found);
      frame->resolution = RegionResolution::kContained;
    } else if (frame->caller.kind == CallerFrame::Kind::kLocalUtm) {
      frame->core = *frame->caller.utm;  // the caller's own grid: no conversion at all
      frame->resolution = RegionResolution::kNone;
    } else if (frame->caller.kind == CallerFrame::Kind::kLocalEnu) {
      HIVT_ASSIGN_OR_RETURN(frame->core, geo::UtmFrameAt(frame->caller.enu_origin, 0, ""));
      frame->resolution = RegionResolution::kNone;
    } else {
      HIVT_ASSIGN_OR_RETURN(frame->core, geo::FrameAroundPoint(*reference, ""));
      frame->resolution = RegionResolution::kNone;
    }
  } else {
    // No agent is valid now: validation refuses the scene; any frame does until then.
    HIVT_ASSIGN_OR_RETURN(frame->core, geo::FrameAroundPoint(geo::LonLat{0.0, 0.0}, ""));
    frame->resolution = RegionResolution::kNone;
  }
  frame->region = scene->region;
  scene->frame = frame->core;  // what an inline Lanelet2 map is built in
  return absl::OkStatus();
}

// A converted state's bounds: within kMaxWgs84DistanceFromCityOriginM of an AV2 city's or a made
// frame's origin, or within kMaxDistanceOutsideRegionM of a region's box.
absl::Status CheckBounds(const std::string& path, const geo::LonLat& wgs84,
                         const geo::CityPoint& core, const ResponseFrame& frame,
                         const std::optional<map::RegionArea>& area) {
  if (area && !scene::CityFromCodeOrName(frame.region)) {
    const double lat_margin = kMaxDistanceOutsideRegionM / kMetresPerDegreeLatitude;
    const double lon_margin = lat_margin / std::max(std::cos(wgs84.lat_deg * M_PI / 180.0), 1e-6);
    const map::LonLatBox& box = area->box;
    if (wgs84.lon_deg < box.min_lon_deg - lon_margin ||
        wgs84.lon_deg > box.max_lon_deg + lon_margin ||
        wgs84.lat_deg < box.min_lat_deg - lat_margin ||
        wgs84.lat_deg > box.max_lat_deg + lat_margin) {
      return InvalidArgument(
          ErrorReason::kInvalidHistory, path,
          absl::StrFormat("lon %.9g, lat %.9g lies more than %.0f km outside the region %s "
                          "(lon %.6f to %.6f, lat %.6f to %.6f)",
                          wgs84.lon_deg, wgs84.lat_deg, kMaxDistanceOutsideRegionM / 1000.0,
                          frame.region, box.min_lon_deg, box.max_lon_deg, box.min_lat_deg,
                          box.max_lat_deg));
    }
    return absl::OkStatus();
  }
  const double distance_m = std::hypot(core.x_m, core.y_m);
  // A caller's own grid (no region holds the scene) spans an MGRS square from its corner.
  const double max_distance_m =
      frame.caller.kind == CallerFrame::Kind::kLocalUtm && frame.region.empty()
          ? kMaxDistanceFromLocalUtmOriginM
          : kMaxWgs84DistanceFromCityOriginM;
  if (distance_m > max_distance_m) {
    return InvalidArgument(
        ErrorReason::kInvalidHistory, path,
        absl::StrFormat("lon %.9g, lat %.9g lies %.1f km from the origin of the %s frame; a "
                        "scene must lie within %.0f km of it%s",
                        wgs84.lon_deg, wgs84.lat_deg, distance_m / 1000.0,
                        frame.region.empty() ? "scene's" : frame.region, max_distance_m / 1000.0,
                        frame.caller.kind == CallerFrame::Kind::kWgs84
                            ? " (WGS84: x longitude, y latitude)"
                            : ""));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<CallerFrame> CallerFrameFromProto(const v1::Scene& in, const std::string& field) {
  CallerFrame caller;
  const bool local =
      in.frame() == v1::COORDINATE_FRAME_LOCAL_ENU || in.frame() == v1::COORDINATE_FRAME_LOCAL_UTM;
  if (in.has_local_frame() && !local) {
    return InvalidArgument(ErrorReason::kInvalidScene, field + ".local_frame",
                           "given for a frame other than LOCAL_ENU or LOCAL_UTM");
  }
  switch (in.frame()) {
    case v1::COORDINATE_FRAME_UNSPECIFIED:
      caller.kind = in.city() == v1::CITY_UNSPECIFIED && !in.region().empty()
                        ? CallerFrame::Kind::kRegion
                        : CallerFrame::Kind::kAv2City;
      return caller;
    case v1::COORDINATE_FRAME_AV2_CITY:
      caller.kind = CallerFrame::Kind::kAv2City;
      return caller;
    case v1::COORDINATE_FRAME_REGION:
      caller.kind = CallerFrame::Kind::kRegion;
      return caller;
    case v1::COORDINATE_FRAME_WGS84:
      caller.kind = CallerFrame::Kind::kWgs84;
      return caller;
    case v1::COORDINATE_FRAME_LOCAL_ENU:
    case v1::COORDINATE_FRAME_LOCAL_UTM:
      break;
    default:
      return InvalidArgument(ErrorReason::kInvalidScene, field + ".frame",
                             absl::StrCat("unknown frame ", static_cast<int>(in.frame())));
  }
  const std::string local_field = field + ".local_frame";
  const v1::LocalFrame& frame = in.local_frame();
  const bool enu = in.frame() == v1::COORDINATE_FRAME_LOCAL_ENU;
  caller.kind = enu ? CallerFrame::Kind::kLocalEnu : CallerFrame::Kind::kLocalUtm;
  if (frame.utm_zone() < 0 || frame.utm_zone() > 60) {
    return InvalidArgument(ErrorReason::kInvalidScene, local_field + ".utm_zone",
                           absl::StrCat(frame.utm_zone(), " is outside 1-60 (0: the origin's)"));
  }
  if (frame.utm_zone() != 0 && (enu || frame.has_origin_mgrs())) {
    return InvalidArgument(ErrorReason::kInvalidScene, local_field + ".utm_zone",
                           enu ? "only LOCAL_UTM has a zone"
                               : "an MGRS origin names its zone itself; leave utm_zone 0");
  }
  switch (frame.origin_case()) {
    case v1::LocalFrame::kOriginWgs84: {
      const geo::LonLat origin{frame.origin_wgs84().lon_deg(), frame.origin_wgs84().lat_deg()};
      HIVT_RETURN_IF_ERROR(CheckOrigin(origin, local_field + ".origin_wgs84"));
      if (enu) {
        caller.enu_origin = origin;
      } else {
        absl::StatusOr<geo::CityFrameParams> utm =
            geo::UtmFrameAt(origin, frame.utm_zone(), "local_utm");
        if (!utm.ok()) {
          return InvalidArgument(ErrorReason::kInvalidScene, local_field, utm.status().message());
        }
        caller.utm = *std::move(utm);
      }
      return caller;
    }
    case v1::LocalFrame::kOriginMgrs: {
      const std::string mgrs_field = local_field + ".origin_mgrs";
      if (enu) {
        absl::StatusOr<geo::LonLat> corner = geo::MgrsToLonLat(frame.origin_mgrs());
        if (!corner.ok()) {
          return InvalidArgument(ErrorReason::kInvalidScene, mgrs_field, corner.status().message());
        }
        caller.enu_origin = *corner;
      } else {
        absl::StatusOr<geo::CityFrameParams> utm = geo::MgrsFrame(frame.origin_mgrs());
        if (!utm.ok()) {
          return InvalidArgument(ErrorReason::kInvalidScene, mgrs_field, utm.status().message());
        }
        caller.utm = *std::move(utm);
      }
      return caller;
    }
    case v1::LocalFrame::ORIGIN_NOT_SET:
      break;
  }
  return InvalidArgument(ErrorReason::kInvalidScene, local_field,
                         "required for LOCAL_ENU and LOCAL_UTM: origin_wgs84 or origin_mgrs");
}

absl::StatusOr<geo::CityFrame*> ThreadCityFrame(const geo::CityFrameParams& params) {
  thread_local std::map<std::string, std::unique_ptr<geo::CityFrame>> frames;
  return ThreadFrame(frames,
                     absl::StrFormat("%s|%d|%a|%a", params.code, params.utm_zone,
                                     params.origin_easting_m, params.origin_northing_m),
                     [&params] { return geo::CityFrame::Create(params); });
}

namespace {

// A scene's valid states as sent, and in WGS84 with the caller's turn at each.
struct CollectedStates {
  std::vector<geo::LonLat> points;  // (x, y) in the caller's frame
  std::vector<StateRef> refs;
  std::vector<geo::LonLat> wgs84;
  std::vector<FrameTurn> caller_turns;
  std::vector<PlaneToGround> plane_to_ground;  // LOCAL_ENU: taken before caller_turns (identity)
};

absl::StatusOr<CollectedStates> CollectStates(const std::string& field, const CallerFrame& caller,
                                              const scene::SceneInput& scene) {
  CollectedStates states;
  for (size_t a = 0; a < scene.agents.size(); ++a) {
    const std::vector<scene::AgentState>& history = scene.agents[a].history;
    for (size_t t = 0; t < history.size(); ++t) {
      if (!history[t].valid) continue;
      const StateRef ref{static_cast<int>(a), static_cast<int>(t)};
      HIVT_RETURN_IF_ERROR(CheckFinite(StatePath(field, ref), history[t]));
      if (caller.kind == CallerFrame::Kind::kWgs84) {
        HIVT_RETURN_IF_ERROR(CheckLonLat(StatePath(field, ref), history[t]));
      }
      states.points.push_back(geo::LonLat{history[t].x_m, history[t].y_m});
      states.refs.push_back(ref);
    }
  }
  HIVT_RETURN_IF_ERROR(CallerToWgs84(caller, field, states.refs, states.points, &states.wgs84,
                                     &states.caller_turns, &states.plane_to_ground));
  return states;
}

// Puts the collected states into `frame`'s settled core frame, in place.
absl::Status ApplyCoreFrame(const std::string& field, const CollectedStates& states,
                            map::RegionDirectory* regions, scene::SceneInput* scene,
                            ResponseFrame* frame) {
  const std::optional<map::RegionArea> area =
      regions != nullptr && !frame->region.empty() ? regions->Area(frame->region) : std::nullopt;
  const size_t n = states.points.size();
  std::vector<geo::CityPoint> core(n);
  std::vector<FrameTurn> turns(n);
  if (SameGrid(frame->caller, frame->core)) {
    const double dx = frame->caller.utm->origin_easting_m - frame->core.origin_easting_m;
    const double dy = frame->caller.utm->origin_northing_m - frame->core.origin_northing_m;
    for (size_t i = 0; i < n; ++i) {
      core[i] = geo::CityPoint{states.points[i].lon_deg + dx, states.points[i].lat_deg + dy};
    }
  } else {
    HIVT_ASSIGN_OR_RETURN(geo::CityFrame * core_frame, ThreadCityFrame(frame->core));
    std::vector<geo::GridFactors> factors(n);
    if (absl::Status status =
            core_frame->ToCity(states.wgs84, absl::MakeSpan(core), absl::MakeSpan(factors));
        !status.ok()) {
      for (size_t i = 0; i < n; ++i) {
        if (!core_frame->ToCity(states.wgs84[i]).ok()) {
          return InvalidArgument(
              ErrorReason::kInvalidHistory, StatePath(field, states.refs[i]),
              absl::StrCat("lon ", states.wgs84[i].lon_deg, ", lat ", states.wgs84[i].lat_deg,
                           " cannot be expressed in the scene's frame"));
        }
      }
      return status;
    }
    for (size_t i = 0; i < n; ++i) {
      turns[i] = FrameTurn{factors[i].convergence_rad + states.caller_turns[i].angle_rad,
                           factors[i].scale * states.caller_turns[i].scale};
    }
  }
  frame->turn_now.clear();
  for (size_t i = 0; i < n; ++i) {
    const StateRef ref = states.refs[i];
    HIVT_RETURN_IF_ERROR(
        CheckBounds(StatePath(field, ref), states.wgs84[i], core[i], *frame, area));
    scene::AgentInput& agent = scene->agents[ref.agent];
    scene::AgentState& state = agent.history[ref.state];
    state.x_m = core[i].x_m;
    state.y_m = core[i].y_m;
    const bool now = static_cast<size_t>(ref.state) + 1 == agent.history.size();
    if (!states.plane_to_ground.empty()) {
      if (now) {
        frame->turn_now[agent.track_id] = TurnAlong(state, states.plane_to_ground[i], turns[i]);
      }
      PlaneStateToGround(states.plane_to_ground[i], &state);
    } else if (now) {
      frame->turn_now[agent.track_id] = turns[i];
    }
    TurnState(turns[i], &state);
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status SceneToCoreFrame(const std::string& field, const CallerFrame& caller,
                              map::RegionDirectory* regions, scene::SceneInput* scene,
                              ResponseFrame* frame) {
  frame->caller = caller;
  frame->turn_now.clear();
  if (!caller.converts()) return SettleRegion(field, std::nullopt, regions, scene, frame);
  HIVT_ASSIGN_OR_RETURN(CollectedStates states, CollectStates(field, caller, *scene));
  std::optional<geo::LonLat> reference;
  const int reference_agent = scene::ReferenceAgentIndex(*scene);
  for (size_t i = 0; i < states.refs.size() && reference_agent >= 0; ++i) {
    if (states.refs[i].agent == reference_agent &&
        static_cast<size_t>(states.refs[i].state) + 1 ==
            scene->agents[reference_agent].history.size()) {
      reference = states.wgs84[i];
    }
  }
  HIVT_RETURN_IF_ERROR(SettleRegion(field, reference, regions, scene, frame));
  return ApplyCoreFrame(field, states, regions, scene, frame);
}

absl::Status SettleSessionFrame(const std::string& field, const CallerFrame& caller,
                                map::RegionDirectory* regions, scene::SceneInput* scene,
                                ResponseFrame* frame) {
  frame->caller = caller;
  frame->turn_now.clear();
  std::optional<geo::LonLat> reference;
  if (caller.converts() && !scene->city && scene->region.empty()) {
    switch (caller.kind) {
      case CallerFrame::Kind::kLocalEnu:
        reference = caller.enu_origin;
        break;
      case CallerFrame::Kind::kLocalUtm:
        reference = geo::LonLat{caller.utm->origin_lon_deg, caller.utm->origin_lat_deg};
        break;
      default:
        return InvalidArgument(ErrorReason::kInvalidScene, field + ".region",
                               "a WGS84 session names its city or region: its tracks are kept "
                               "in that region's frame from the open on");
    }
  }
  return SettleRegion(field, reference, regions, scene, frame);
}

absl::Status StatesToSessionFrame(const std::string& field, map::RegionDirectory* regions,
                                  scene::SceneInput* scene, ResponseFrame* frame) {
  if (!frame->caller.converts()) return absl::OkStatus();
  HIVT_ASSIGN_OR_RETURN(CollectedStates states, CollectStates(field, frame->caller, *scene));
  return ApplyCoreFrame(field, states, regions, scene, frame);
}

absl::Status ForecastToCallerFrame(const ResponseFrame& frame, v1::SceneForecast* out) {
  if (!frame.caller.converts()) return absl::OkStatus();
  std::vector<geo::CityPoint> core;
  // LOCAL_ENU: each agent's core heading and the index of its first point, where its heading goes
  // onto the plane exactly (turn_now's single angle is exact only along the heading it came in
  // with, the plane's shear aside).
  struct PlaneHeading {
    v1::AgentForecast* agent;
    double core_heading_rad;
    size_t point;
  };
  std::vector<PlaneHeading> plane_headings;
  for (v1::AgentForecast& agent : *out->mutable_agents()) {
    if (frame.caller.kind == CallerFrame::Kind::kLocalEnu && agent.trajectories_size() > 0 &&
        agent.trajectories(0).points_size() > 0) {
      plane_headings.push_back({&agent, agent.heading_rad(), core.size()});
    }
    auto found = frame.turn_now.find(agent.track_id());
    if (found == frame.turn_now.end()) {
      return MakeError(
          absl::StatusCode::kInternal, ErrorReason::kInternal,
          absl::StrCat("forecast: agent \"", agent.track_id(), "\" has no position now"));
    }
    const FrameTurn& turn = found->second;
    agent.set_heading_rad(std::remainder(agent.heading_rad() - turn.angle_rad, 2 * M_PI));
    for (v1::Trajectory& trajectory : *agent.mutable_trajectories()) {
      for (v1::TrajectoryPoint& point : *trajectory.mutable_points()) {
        core.push_back(geo::CityPoint{point.x(), point.y()});
        point.set_scale_longitudinal_m(point.scale_longitudinal_m() / turn.scale);
        point.set_scale_lateral_m(point.scale_lateral_m() / turn.scale);
      }
    }
  }
  std::vector<geo::CityPoint> caller_points(core.size());
  if (SameGrid(frame.caller, frame.core)) {
    const double dx = frame.caller.utm->origin_easting_m - frame.core.origin_easting_m;
    const double dy = frame.caller.utm->origin_northing_m - frame.core.origin_northing_m;
    for (size_t i = 0; i < core.size(); ++i) {
      caller_points[i] = geo::CityPoint{core[i].x_m - dx, core[i].y_m - dy};
    }
  } else {
    absl::Status status = [&]() -> absl::Status {
      HIVT_ASSIGN_OR_RETURN(geo::CityFrame * core_frame, ThreadCityFrame(frame.core));
      std::vector<geo::LonLat> wgs84(core.size());
      HIVT_RETURN_IF_ERROR(core_frame->ToWgs84(core, absl::MakeSpan(wgs84)));
      switch (frame.caller.kind) {
        case CallerFrame::Kind::kLocalEnu: {
          HIVT_ASSIGN_OR_RETURN(geo::EnuFrame * enu, ThreadEnuFrame(frame.caller.enu_origin));
          std::vector<geo::EnuPoint> plane(core.size());
          HIVT_RETURN_IF_ERROR(enu->ToEnu(wgs84, absl::MakeSpan(plane)));
          for (size_t i = 0; i < core.size(); ++i) {
            caller_points[i] = geo::CityPoint{plane[i].east_m, plane[i].north_m};
          }
          std::vector<geo::LonLat> at(plane_headings.size());
          for (size_t k = 0; k < at.size(); ++k) at[k] = wgs84[plane_headings[k].point];
          std::vector<geo::CityPoint> unused(at.size());
          std::vector<geo::GridFactors> factors(at.size());
          HIVT_RETURN_IF_ERROR(
              core_frame->ToCity(at, absl::MakeSpan(unused), absl::MakeSpan(factors)));
          for (size_t k = 0; k < at.size(); ++k) {
            const double ground_rad =
                plane_headings[k].core_heading_rad - factors[k].convergence_rad;
            const geo::EnuPlaneAxes axes = enu->AxesAt(at[k]);
            const double c = std::cos(ground_rad);
            const double s = std::sin(ground_rad);
            plane_headings[k].agent->set_heading_rad(
                std::atan2(c * axes.true_east.north_m + s * axes.true_north.north_m,
                           c * axes.true_east.east_m + s * axes.true_north.east_m));
          }
          return absl::OkStatus();
        }
        case CallerFrame::Kind::kLocalUtm: {
          HIVT_ASSIGN_OR_RETURN(geo::CityFrame * grid, ThreadCityFrame(*frame.caller.utm));
          return grid->ToCity(wgs84, absl::MakeSpan(caller_points));
        }
        default:
          for (size_t i = 0; i < core.size(); ++i) {
            caller_points[i] = geo::CityPoint{wgs84[i].lon_deg, wgs84[i].lat_deg};
          }
          return absl::OkStatus();
      }
    }();
    if (!status.ok()) {
      return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                       absl::StrCat("forecast into the caller's frame: ", status.message()));
    }
  }
  size_t next = 0;
  for (v1::AgentForecast& agent : *out->mutable_agents()) {
    for (v1::Trajectory& trajectory : *agent.mutable_trajectories()) {
      for (v1::TrajectoryPoint& point : *trajectory.mutable_points()) {
        point.set_x(caller_points[next].x_m);
        point.set_y(caller_points[next].y_m);
        ++next;
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace hivt::service
