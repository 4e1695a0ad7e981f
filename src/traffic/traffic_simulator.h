// SimulateTraffic: one synthetic 11 s scene (110 steps at 10 Hz) on a real road graph, in the form
// of an Argoverse 2 scenario. Vehicles follow lanes with the intelligent driver model (desired
// speeds, comfortable accelerations, gaps to the car ahead), slow down for curves, choose a
// successor at random where lanes split (turns at intersections), change to same-direction
// neighbours, and stop at stop lines while their signal is red. Cyclists ride at the right edge of
// the lanes; pedestrians walk, pause and cross beside them; parked cars and static objects stand at
// the kerb. The ego vehicle (track "AV") observes what lies within its sensor range.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include "scene/scene_input.h"
#include "traffic/road_graph.h"

namespace hivt::traffic {

inline constexpr int kScenarioSteps = 110;  // 50 history + 60 future, as in AV2

struct TrafficOptions {
  // Agents per scene, drawn uniformly from [min, max] each.
  int min_vehicles = 6;
  int max_vehicles = 24;
  int max_cyclists = 3;
  int max_pedestrians = 10;
  int max_parked = 20;  // real scenes hold many parked cars
  // Agents start on lanes within this distance of the ego vehicle's start.
  double spawn_radius_m = 60.0;
  // Tracks are observed at the steps their agent lies within this distance of the ego vehicle.
  double sensor_range_m = 80.0;
  // Share of tracks (not the ego, focal or scored ones) seen only for part of the scene.
  double partial_track_share = 0.3;
  // Share of stop lines with a signal, and the signal's red and green phase lengths.
  double signal_share = 0.6;
  double min_red_s = 8.0;
  double max_red_s = 30.0;
  double min_green_s = 8.0;
  double max_green_s = 30.0;
  // Share of vehicles that change lanes once where a same-direction neighbour exists.
  double lane_change_share = 0.3;
  // Standard deviation of the slowly varying position error of the tracks.
  double position_noise_m = 0.05;
  // Seconds simulated before step 0 so that gaps and speeds settle.
  double warm_up_s = 3.0;
  absl::Status Validate() const;
};

struct SimulatedTrack {
  std::string track_id;
  scene::ObjectType object_type = scene::ObjectType::kVehicle;
  int object_category = 1;                // AV2: 0 fragment, 1 unscored, 2 scored, 3 focal
  std::vector<scene::AgentState> states;  // kScenarioSteps slots, valid where observed
};

struct SimulatedScene {
  std::string scenario_id;
  // The scenario's city column: an AV2 city's name ("miami"), or the name of the region whose
  // frame the positions are in ("liechtenstein").
  std::string city;
  std::string focal_track_id;
  std::vector<SimulatedTrack> tracks;  // the ego vehicle "AV" first
};

// One scene drawn from `seed`; the same graph, options and seed give the same scene. Fails with
// INVALID_ARGUMENT for invalid options and FAILED_PRECONDITION when the graph has no vehicle lane
// or no draw gives a moving vehicle observed throughout near the ego (the focal agent).
absl::StatusOr<SimulatedScene> SimulateTraffic(const RoadGraph& graph, const std::string& city,
                                               const TrafficOptions& options, uint64_t seed,
                                               const std::string& scenario_id);

// The scene as an AV2 scenario.csv: one row per track and observed step, the columns (and their
// order) of the AV2 files, positions in millimetres.
std::string ScenarioCsv(const SimulatedScene& scene);

}  // namespace hivt::traffic
