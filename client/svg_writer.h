// Writes a forecast picture: map lanes, agent histories, ground truth, and the K forecasts with
// opacity by probability, in the city frame (y up).
#pragma once

#include <filesystem>
#include <vector>

#include <absl/status/status.h>

#include "hivt/v1/prediction_service.pb.h"
#include "map/lane_polyline.h"
#include "scene/scenario_csv.h"

namespace hivt::client {

absl::Status WriteForecastSvg(const std::filesystem::path& path,
                              const scene::ScenarioFile& scenario,
                              const std::vector<map::LanePolyline>& lanes,
                              const v1::SceneForecast& forecast);

}  // namespace hivt::client
