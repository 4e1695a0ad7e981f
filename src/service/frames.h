// Scene frames at the edge (docs/api.md section 2). The core works in one frame per scene, the
// frame of the region that serves it (a geo::CityFrameParams: a UTM zone minus an origin). A scene
// comes in the AV2 city frame of its city, in a region's frame, in WGS84, on a tangent plane of its
// own (LOCAL_ENU) or on a UTM grid minus an origin of its own (LOCAL_UTM, Autoware's MGRS frames).
// Here its region and core frame are resolved and its states converted into that frame, with one
// batched PROJ call per step; its forecast goes back the same way, into the frame it was asked in.
//
// Conventions (proto/hivt/v1/scene.proto, forecast.proto): in WGS84, x is longitude and y latitude
// in degrees; headings are radians counter-clockwise from true east and velocities m/s east and
// north, both in the local east-north frame at the state's position; forecast scales are metres on
// the ground. In a local frame, headings and velocities are along the frame's own axes. A
// direction turns between frames by the angle between their axes at the point and stretches by the
// ratio of their scales there; a forecast's heading and scales turn back with the values at the
// agent's position now.
#pragma once

#include <optional>
#include <string>
#include <unordered_map>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include "geo/city_frame.h"
#include "hivt/v1/forecast.pb.h"
#include "hivt/v1/scene.pb.h"
#include "map/region_area.h"
#include "scene/scene_input.h"
#include "serving/metrics.h"

namespace hivt::service {

// A WGS84 scene of an AV2 city, or of a frame made around a point no region holds, may reach this
// far from its frame's origin; farther is INVALID_ARGUMENT (the wrong city, or swapped longitude
// and latitude).
inline constexpr double kMaxWgs84DistanceFromCityOriginM = 100'000.0;
// A named or found region's states may lie this far outside its box.
inline constexpr double kMaxDistanceOutsideRegionM = 10'000.0;
// A LOCAL_UTM scene that no region holds is served in the caller's own grid: its states may lie
// this far from the grid's origin, which covers an MGRS 100 km square from its south-west corner.
inline constexpr double kMaxDistanceFromLocalUtmOriginM = 150'000.0;

// The metadata key naming the region a call was served in: a Predict's trailer when all its
// scenes were served in one region, a session's initial metadata. Load balancers may route on
// the same key sent as a request header (deploy/compose/nginx/nginx-region-affinity.conf).
inline constexpr char kRegionMetadataKey[] = "x-hivt-region";

// The frame a scene's states come in, as sent.
struct CallerFrame {
  enum class Kind { kAv2City, kRegion, kWgs84, kLocalEnu, kLocalUtm };
  Kind kind = Kind::kAv2City;
  geo::LonLat enu_origin;                   // kLocalEnu
  std::optional<geo::CityFrameParams> utm;  // kLocalUtm: the caller's grid frame
  // The states need converting into the core frame (and the forecast back).
  bool converts() const { return kind != Kind::kAv2City && kind != Kind::kRegion; }
};

// Reads Scene.frame and Scene.local_frame, naming `field` ("scenes[0]"): an unknown frame, a
// local frame missing for LOCAL_ENU / LOCAL_UTM or given for another frame, an origin that is not
// on the globe, a malformed MGRS reference or a UTM zone outside 0-60 are INVALID_ARGUMENT.
// UNSPECIFIED reads as AV2_CITY with a city, else as REGION.
absl::StatusOr<CallerFrame> CallerFrameFromProto(const v1::Scene& in, const std::string& field);

// A direction's turn from the caller's frame into the core frame at one point: rotate by
// `angle_rad` (counter-clockwise) and stretch by `scale`.
struct FrameTurn {
  double angle_rad = 0.0;
  double scale = 1.0;
};

using serving::RegionResolution;

// How a scene's forecast goes back: into the frame the scene came in.
struct ResponseFrame {
  CallerFrame caller;
  geo::CityFrameParams core;  // the scene's core frame
  std::string region;         // the region whose frame `core` is; empty when none holds the scene
  RegionResolution resolution = RegionResolution::kCity;
  // Frames that convert: the turn at each agent's position now (agents valid now), by track id.
  std::unordered_map<std::string, FrameTurn> turn_now;
};

// Settles `scene`'s region and core frame, and converts its valid states into that frame in place:
// - AV2_CITY: the city's frame, the city's code as region (no conversion);
// - REGION: the named region's frame (an AV2 code: its city's), no conversion;
// - WGS84, LOCAL_ENU, LOCAL_UTM: the frame of the scene's city, else of its named region, else of
//   the smallest region holding the reference agent now (`regions`), else, with no region (the
//   OSM rung is skipped, flagged): LOCAL_UTM the caller's own grid, LOCAL_ENU the UTM frame at the
//   plane's origin, WGS84 a frame made around that agent (geo::FrameAroundPoint).
// `scene->city` and `scene->region` come in as sent (SceneSettingsFromProto) and go out settled;
// `regions` may be null (no regions configured). INVALID_ARGUMENT, naming `field` and the state's
// path: a region not configured, a non-finite coordinate, a longitude or latitude off the globe, a
// WGS84 state farther than kMaxWgs84DistanceFromCityOriginM from an AV2 city's (or a made frame's)
// origin or farther than kMaxDistanceOutsideRegionM outside a region's box, an ENU state beyond
// geo::kMaxEnuDistanceM.
absl::Status SceneToCoreFrame(const std::string& field, const CallerFrame& caller,
                              map::RegionDirectory* regions, scene::SceneInput* scene,
                              ResponseFrame* frame);

// A session's frame, settled at its open (it has no agents yet): as SceneToCoreFrame, except
// that a session in a local frame without a city or region is served in the region holding its
// frame's origin (an MGRS origin: its square's south-west corner), else in its own grid (LOCAL_UTM)
// or the UTM frame at its plane's origin (LOCAL_ENU), and a WGS84 session must name its city or
// region. A session whose area the origin does not show names its region to get OSM lanes.
absl::Status SettleSessionFrame(const std::string& field, const CallerFrame& caller,
                                map::RegionDirectory* regions, scene::SceneInput* scene,
                                ResponseFrame* frame);

// A session frame's states (as one-state agents) into the core frame `frame` settled at the open,
// with the same conversions and checks as SceneToCoreFrame; `frame->turn_now` is replaced.
absl::Status StatesToSessionFrame(const std::string& field, map::RegionDirectory* regions,
                                  scene::SceneInput* scene, ResponseFrame* frame);

// Rewrites `out`, written from a core-frame forecast, in the caller's frame: points (batched PROJ
// calls), each agent's heading and its scales. Nothing for AV2_CITY and REGION scenes. INTERNAL
// (our bug) when a point cannot be converted or an agent has no turn.
absl::Status ForecastToCallerFrame(const ResponseFrame& frame, v1::SceneForecast* out);

// This thread's CityFrame of `params`, made on first use and kept until the thread ends (at most
// 64 a thread; more start the set over). PROJ objects are confined to one thread
// (geo/city_frame.h) and cost about 0.2 ms to make.
absl::StatusOr<geo::CityFrame*> ThreadCityFrame(const geo::CityFrameParams& params);

}  // namespace hivt::service
