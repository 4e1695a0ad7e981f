#include "service/wgs84_frame.h"

#include <array>
#include <cmath>
#include <memory>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "common/error_reason.h"
#include "common/status_macros.h"

namespace hivt::service {
namespace {

// Where a converted point came from: agent and state index.
struct StateRef {
  int agent = 0;
  int state = 0;
};

std::string StatePath(const std::string& field, StateRef ref) {
  return absl::StrCat(field, ".agents[", ref.agent, "].states[", ref.state, "]");
}

// The checks only the WGS84 frame needs, before PROJ sees the point. A non-finite value reads as
// validation would report it in the city frame.
absl::Status CheckLonLat(const std::string& path, const scene::AgentState& state) {
  if (!std::isfinite(state.x_m)) {
    return InvalidArgument(ErrorReason::kInvalidHistory, path + ".x", "not finite");
  }
  if (!std::isfinite(state.y_m)) {
    return InvalidArgument(ErrorReason::kInvalidHistory, path + ".y", "not finite");
  }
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

// After a failed batch: the first point PROJ cannot take, named by its state (the batch's own
// error only knows its index).
absl::Status FirstUnconvertible(geo::CityFrame& frame, const std::string& field,
                                const std::vector<geo::LonLat>& points,
                                const std::vector<StateRef>& refs, absl::Status batch_error) {
  for (size_t i = 0; i < points.size(); ++i) {
    if (!frame.ToCity(points[i]).ok()) {
      return InvalidArgument(ErrorReason::kInvalidHistory, StatePath(field, refs[i]),
                             absl::StrCat("lon ", points[i].lon_deg, ", lat ", points[i].lat_deg,
                                          " cannot be expressed in the ",
                                          std::string(frame.Params().code), " city frame"));
    }
  }
  return batch_error;
}

// Turns an ENU direction into the city frame at a point with `factors`.
void HeadingToCity(const geo::GridFactors& factors, scene::AgentState* state) {
  if (state->heading_rad && std::isfinite(*state->heading_rad)) {
    *state->heading_rad += factors.convergence_rad;
  }
  if (!state->velocity_x_mps && !state->velocity_y_mps) return;
  // A missing component means 0 m/s (as the core reads it); a non-finite one is left for
  // validation to name.
  const double east_mps = state->velocity_x_mps.value_or(0.0);
  const double north_mps = state->velocity_y_mps.value_or(0.0);
  if (!std::isfinite(east_mps) || !std::isfinite(north_mps)) return;
  const double c = std::cos(factors.convergence_rad) * factors.scale;
  const double s = std::sin(factors.convergence_rad) * factors.scale;
  state->velocity_x_mps = c * east_mps - s * north_mps;
  state->velocity_y_mps = s * east_mps + c * north_mps;
}

}  // namespace

absl::StatusOr<geo::CityFrame*> ThreadCityFrame(scene::City city) {
  thread_local std::array<std::unique_ptr<geo::CityFrame>, scene::kNumCities> frames;
  std::unique_ptr<geo::CityFrame>& frame = frames[static_cast<size_t>(city)];
  if (frame == nullptr) {
    HIVT_ASSIGN_OR_RETURN(frame, geo::CityFrame::Create(scene::CityCode(city)));
  }
  return frame.get();
}

absl::Status SceneToCityFrame(const std::string& field, scene::SceneInput* scene,
                              ResponseFrame* frame) {
  frame->city = scene->city;
  frame->wgs84 = true;
  frame->factors_now.clear();
  std::vector<geo::LonLat> points;
  std::vector<StateRef> refs;
  for (size_t a = 0; a < scene->agents.size(); ++a) {
    const std::vector<scene::AgentState>& history = scene->agents[a].history;
    for (size_t t = 0; t < history.size(); ++t) {
      if (!history[t].valid) continue;
      const StateRef ref{static_cast<int>(a), static_cast<int>(t)};
      HIVT_RETURN_IF_ERROR(CheckLonLat(StatePath(field, ref), history[t]));
      points.push_back(geo::LonLat{history[t].x_m, history[t].y_m});
      refs.push_back(ref);
    }
  }
  HIVT_ASSIGN_OR_RETURN(geo::CityFrame * city_frame, ThreadCityFrame(scene->city));
  std::vector<geo::CityPoint> city(points.size());
  std::vector<geo::GridFactors> factors(points.size());
  if (absl::Status status =
          city_frame->ToCity(points, absl::MakeSpan(city), absl::MakeSpan(factors));
      !status.ok()) {
    return FirstUnconvertible(*city_frame, field, points, refs, std::move(status));
  }
  for (size_t i = 0; i < points.size(); ++i) {
    const double distance_m = std::hypot(city[i].x_m, city[i].y_m);
    if (distance_m > kMaxWgs84DistanceFromCityOriginM) {
      return InvalidArgument(
          ErrorReason::kInvalidHistory, StatePath(field, refs[i]),
          absl::StrFormat("lon %.9g, lat %.9g lies %.1f km from the %s city frame origin; a "
                          "WGS84 scene must lie within %.0f km of its city (x longitude, y "
                          "latitude)",
                          points[i].lon_deg, points[i].lat_deg, distance_m / 1000.0,
                          std::string(city_frame->Params().code),
                          kMaxWgs84DistanceFromCityOriginM / 1000.0));
    }
    scene::AgentInput& agent = scene->agents[refs[i].agent];
    scene::AgentState& state = agent.history[refs[i].state];
    state.x_m = city[i].x_m;
    state.y_m = city[i].y_m;
    HeadingToCity(factors[i], &state);
    if (static_cast<size_t>(refs[i].state) + 1 == agent.history.size()) {
      frame->factors_now[agent.track_id] = factors[i];
    }
  }
  return absl::OkStatus();
}

absl::Status ForecastToWgs84(const ResponseFrame& frame, v1::SceneForecast* out) {
  std::vector<geo::CityPoint> city;
  for (v1::AgentForecast& agent : *out->mutable_agents()) {
    auto found = frame.factors_now.find(agent.track_id());
    if (found == frame.factors_now.end()) {
      return MakeError(
          absl::StatusCode::kInternal, ErrorReason::kInternal,
          absl::StrCat("WGS84 forecast: agent \"", agent.track_id(), "\" has no position now"));
    }
    const geo::GridFactors& factors = found->second;
    agent.set_heading_rad(std::remainder(agent.heading_rad() - factors.convergence_rad, 2 * M_PI));
    for (v1::Trajectory& trajectory : *agent.mutable_trajectories()) {
      for (v1::TrajectoryPoint& point : *trajectory.mutable_points()) {
        city.push_back(geo::CityPoint{point.x(), point.y()});
        point.set_scale_longitudinal_m(point.scale_longitudinal_m() / factors.scale);
        point.set_scale_lateral_m(point.scale_lateral_m() / factors.scale);
      }
    }
  }
  HIVT_ASSIGN_OR_RETURN(geo::CityFrame * city_frame, ThreadCityFrame(frame.city));
  std::vector<geo::LonLat> wgs84(city.size());
  if (absl::Status status = city_frame->ToWgs84(city, absl::MakeSpan(wgs84)); !status.ok()) {
    return MakeError(absl::StatusCode::kInternal, ErrorReason::kInternal,
                     absl::StrCat("WGS84 forecast: ", status.message()));
  }
  size_t next = 0;
  for (v1::AgentForecast& agent : *out->mutable_agents()) {
    for (v1::Trajectory& trajectory : *agent.mutable_trajectories()) {
      for (v1::TrajectoryPoint& point : *trajectory.mutable_points()) {
        point.set_x(wgs84[next].lon_deg);
        point.set_y(wgs84[next].lat_deg);
        ++next;
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace hivt::service
