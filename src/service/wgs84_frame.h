// WGS84 scenes at the edge. The core works in AV2 city frames, so a scene sent with
// COORDINATE_FRAME_WGS84 is converted into its city's frame on the way in, and its forecast back
// into WGS84 on the way out, through the calling thread's geo::CityFrame of that city.
//
// Conventions (proto/hivt/v1/scene.proto, forecast.proto): x is longitude and y latitude in
// degrees; headings are radians counter-clockwise from true east and velocities m/s east and
// north, both in the local east-north frame (ENU) at the state's position; forecast scales are
// metres on the ground. The city frame's x and y are UTM grid east and north, which turn from
// true east and north by the grid convergence and stretch by the UTM scale factor
// (geo::GridFactors). Both are corrected per point: a heading gains the convergence, a velocity
// turns by it and scales by the factor, and the forecast's heading and scales are turned back
// with the factors at the agent's position now.
#pragma once

#include <string>
#include <unordered_map>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include "geo/city_frame.h"
#include "hivt/v1/forecast.pb.h"
#include "scene/scene_input.h"

namespace hivt::service {

// A WGS84 scene may reach this far from its city's frame origin; farther is INVALID_ARGUMENT
// (the wrong city, or swapped longitude and latitude).
inline constexpr double kMaxWgs84DistanceFromCityOriginM = 100'000.0;

// How a scene's forecast goes back: in the frame, and city, the scene came in.
struct ResponseFrame {
  scene::City city = scene::City::kAustin;
  bool wgs84 = false;
  // WGS84 only: the grid factors at each agent's position now (agents valid now), by track id.
  std::unordered_map<std::string, geo::GridFactors> factors_now;
};

// This thread's CityFrame of `city`, made on first use and kept until the thread ends. PROJ
// objects are confined to one thread (geo/city_frame.h) and cost about 0.2 ms to make, so every
// thread that converts keeps one per city it has seen (six at most) rather than one per request.
absl::StatusOr<geo::CityFrame*> ThreadCityFrame(scene::City city);

// Converts `scene`, translated from a WGS84 Scene as sent (x_m longitude, y_m latitude in degrees;
// headings and velocities ENU), into its city frame in place, with one batched PROJ call, and
// fills `frame`. Only valid states are read. INVALID_ARGUMENT, with `field` ("scenes[0]") and the
// state's path, for a non-finite coordinate, a longitude outside [-180, 180], a latitude outside
// [-90, 90], or a point beyond kMaxWgs84DistanceFromCityOriginM from the city's origin.
absl::Status SceneToCityFrame(const std::string& field, scene::SceneInput* scene,
                              ResponseFrame* frame);

// Rewrites `out`, written from a city-frame forecast of a scene sent in WGS84, in WGS84: points
// to longitude/latitude (one batched PROJ call), each agent's heading to ENU and its scales to
// ground metres. INTERNAL (our bug) when a point cannot be converted or an agent has no factors.
absl::Status ForecastToWgs84(const ResponseFrame& frame, v1::SceneForecast* out);

}  // namespace hivt::service
