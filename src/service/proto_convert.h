// Translation between hivt.v1 messages and the core's plain types. Enum and frame checks that
// only the wire can violate (UNSPECIFIED values, unknown numbers) happen here, named by field.
#pragma once

#include <string>
#include <vector>

#include <absl/status/statusor.h>

#include "hivt/v1/prediction_service.pb.h"
#include "map/region_cache.h"
#include "scene/scene_input.h"
#include "scene/track_history.h"
#include "service/frames.h"
#include "serving/predictor.h"

namespace hivt::service {

// The core's scenes, each in its core frame (service/frames.h): scenes in WGS84 or a local frame
// are converted here, finding their region in `regions` (null: none configured). `frames`, when
// given, receives each scene's ResponseFrame, in request order, for its answer.
absl::StatusOr<std::vector<scene::SceneInput>> FromProto(
    const v1::PredictRequest& request, map::RegionDirectory* regions,
    std::vector<ResponseFrame>* frames = nullptr);

// A scene's settings without its agents (session opens; Predict's scenes start here): id, city,
// map source and map, selection, horizon and modes, city and region as sent (checked against
// each other and the frame). `*caller` receives the frame the scene's states come in.
absl::StatusOr<scene::SceneInput> SceneSettingsFromProto(const v1::Scene& in,
                                                         const std::string& field,
                                                         CallerFrame* caller);

// A session frame's objects as sent (in the session's frame); enum values checked, naming
// `field` ("frame") and the object's path.
absl::StatusOr<scene::TrackedFrame> FromProto(const v1::SessionFrame& in, const std::string& field);

// A forecast as a caller holds it (a session's previous answer, with its mode ids), in the
// frame it was answered in.
std::vector<scene::AgentForecast> AgentForecastsFromProto(const v1::SceneForecast& in);

// In the core frame, as the core answers.
void ToProto(const scene::SceneForecast& forecast, v1::SceneForecast* out);
// In the frame its scene came in (`frame`, from FromProto); INTERNAL when PROJ fails.
absl::Status ToProto(const scene::SceneForecast& forecast, const ResponseFrame& frame,
                     v1::SceneForecast* out);

void ToProto(const serving::PredictorInfo& info, bool is_default, v1::ModelInfo* out);

v1::MapSource ToProto(scene::MapSource source);

// INVALID_ARGUMENT naming `field` for UNSPECIFIED or an unknown number.
absl::StatusOr<scene::City> CityFromProto(v1::City city, const std::string& field);
v1::City ToProto(scene::City city);

// `source`: MAP_SOURCE_OSM for an OSM region, MAP_SOURCE_LANELET2 for a preloaded Lanelet2 map.
void ToProto(const map::RegionStatus& status, v1::MapSource source, v1::Region* out);

}  // namespace hivt::service
