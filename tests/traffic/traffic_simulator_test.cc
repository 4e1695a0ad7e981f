// The simulator's scenes: deterministic per seed, AV2 scenario files the reader accepts and the
// preprocessing turns into model input, physically plausible tracks, and red signals that hold
// the traffic at their stop line.
#include "traffic/traffic_simulator.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "inspect/scene_source.h"
#include "map/hd_map_loader.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"

namespace hivt::traffic {
namespace {

const std::filesystem::path kMiamiScene =
    SourceDir() / "data/scenes/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000";

const RoadGraph& MiamiGraph() {
  static const RoadGraph graph = [] {
    absl::StatusOr<std::filesystem::path> file = scene::FindHdMapFile(kMiamiScene);
    absl::StatusOr<map::HdMap> map = map::LoadHdMapFile(*file);
    return RoadGraphFromHdMap(*map);
  }();
  return graph;
}

SimulatedScene Simulate(uint64_t seed, const TrafficOptions& options = {}) {
  absl::StatusOr<SimulatedScene> scene =
      SimulateTraffic(MiamiGraph(), "miami", options, seed, "synthetic_test");
  EXPECT_TRUE(scene.ok()) << scene.status();
  return scene.ok() ? *std::move(scene) : SimulatedScene{};
}

TEST(TrafficSimulatorTest, TheSameSeedGivesTheSameSceneAndAnotherSeedAnother) {
  EXPECT_EQ(ScenarioCsv(Simulate(7)), ScenarioCsv(Simulate(7)));
  EXPECT_NE(ScenarioCsv(Simulate(7)), ScenarioCsv(Simulate(8)));
}

TEST(TrafficSimulatorTest, ScenesReadBackAsAv2ScenariosWithFocalScoredAndEgo) {
  const SimulatedScene simulated = Simulate(3);
  absl::StatusOr<scene::ScenarioFile> file =
      scene::ParseScenarioCsv(ScenarioCsv(simulated), "synthetic.csv");
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->scenario_id, "synthetic_test");
  EXPECT_EQ(file->focal_track_id, simulated.focal_track_id);
  EXPECT_EQ(file->scene.city, scene::City::kMiami);
  ASSERT_EQ(file->scene.agents.size(), simulated.tracks.size());
  EXPECT_EQ(file->scene.agents[0].track_id, "AV");
  EXPECT_EQ(file->scene.agents[0].role, scene::AgentRole::kAv);
  int focal = 0, scored = 0;
  for (size_t k = 0; k < file->scene.agents.size(); ++k) {
    const scene::AgentInput& agent = file->scene.agents[k];
    if (agent.role == scene::AgentRole::kFocal) {
      ++focal;
      EXPECT_EQ(agent.object_type, scene::ObjectType::kVehicle);
      for (const scene::AgentState& state : agent.history) EXPECT_TRUE(state.valid);
      for (const scene::AgentState& state : file->futures[k]) EXPECT_TRUE(state.valid);
    }
    scored += agent.role == scene::AgentRole::kScored;
    // Positions written in millimetres.
    for (size_t s = 0; s < agent.history.size(); ++s) {
      if (!agent.history[s].valid) continue;
      EXPECT_NEAR(agent.history[s].x_m, simulated.tracks[k].states[s].x_m, 5e-4);
    }
  }
  EXPECT_EQ(focal, 1);
  EXPECT_LE(scored, 5);
}

TEST(TrafficSimulatorTest, ScenesPreprocessOnTheirHdMap) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("hivt_traffic_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "scenario.csv") << ScenarioCsv(Simulate(11));
  inspect::SceneSourceOptions options;
  options.scene_dir = dir;
  options.hd_map_file = scene::FindHdMapFile(kMiamiScene).value();
  absl::StatusOr<std::unique_ptr<inspect::LoadedScene>> loaded = inspect::LoadScene(options);
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_GT((*loaded)->encoded.num_nodes, 5);
  EXPECT_GT((*loaded)->encoded.lane_segments.size(), 50u);
}

TEST(TrafficSimulatorTest, TracksMoveLikeRoadUsers) {
  for (uint64_t seed = 0; seed < 8; ++seed) {
    const SimulatedScene scene = Simulate(seed);
    for (const SimulatedTrack& track : scene.tracks) {
      const double max_speed_mps = track.object_type == scene::ObjectType::kPedestrian ? 2.0
                                   : track.object_type == scene::ObjectType::kCyclist  ? 7.5
                                                                                       : 16.5;
      for (size_t s = 1; s < track.states.size(); ++s) {
        const scene::AgentState& a = track.states[s - 1];
        const scene::AgentState& b = track.states[s];
        if (!a.valid || !b.valid) continue;
        const double speed = std::hypot(*b.velocity_x_mps, *b.velocity_y_mps);
        EXPECT_LE(speed, max_speed_mps) << track.track_id << " step " << s;
        // One step's displacement: the speed's worth plus the tracking noise.
        EXPECT_LE(std::hypot(b.x_m - a.x_m, b.y_m - a.y_m), 0.1 * max_speed_mps + 0.2)
            << track.track_id << " step " << s;
        const double accel = std::hypot(*b.velocity_x_mps - *a.velocity_x_mps,
                                        *b.velocity_y_mps - *a.velocity_y_mps) /
                             0.1;
        if (track.object_type == scene::ObjectType::kVehicle) {
          // Braking is bounded; turning changes the velocity's direction at lateral acceleration.
          EXPECT_LE(accel, 12.0) << track.track_id << " step " << s;
        }
      }
    }
  }
}

// A straight 200 m road into a 30 m intersection lane.
RoadGraph StraightApproach() {
  RoadGraph graph;
  RoadLane approach;
  for (int x = 0; x <= 200; x += 10)
    approach.points_city_m.push_back({static_cast<double>(x), 0.0});
  for (const map::Point2& p : approach.points_city_m) approach.arc_m.push_back(p.x_m);
  approach.stop_line_arc_m = 200.0;
  approach.successors = {1};
  RoadLane crossing;
  crossing.points_city_m = {{200.0, 0.0}, {215.0, 0.0}, {230.0, 0.0}};
  crossing.arc_m = {0.0, 15.0, 30.0};
  crossing.is_intersection = true;
  graph.lanes = {approach, crossing};
  return graph;
}

TEST(TrafficSimulatorTest, RedSignalsHoldTrafficBeforeTheStopLine) {
  TrafficOptions options;
  options.signal_share = 1.0;
  options.min_red_s = options.max_red_s = 1000.0;  // red for the whole scene, almost surely
  options.min_green_s = options.max_green_s = 1e-6;
  options.min_vehicles = 4;
  options.max_vehicles = 8;
  options.max_pedestrians = 0;
  options.max_cyclists = 0;
  options.max_parked = 0;
  options.position_noise_m = 0.0;
  options.partial_track_share = 0.0;
  options.sensor_range_m = 1000.0;
  int held = 0, stopped_at_the_line = 0;
  for (uint64_t seed = 0; seed < 5; ++seed) {
    absl::StatusOr<SimulatedScene> scene =
        SimulateTraffic(StraightApproach(), "miami", options, seed, "red");
    ASSERT_TRUE(scene.ok()) << scene.status();
    for (const SimulatedTrack& track : scene->tracks) {
      const scene::AgentState& end = track.states.back();
      stopped_at_the_line +=
          end.x_m > 185.0 && end.x_m < 200.0 && std::abs(*end.velocity_x_mps) < 0.1;
      // Far enough from the line at the start to stop comfortably, a vehicle never passes it.
      if (track.states[0].x_m > 120.0) continue;
      ++held;
      for (const scene::AgentState& state : track.states) EXPECT_LT(state.x_m, 200.0);
    }
  }
  EXPECT_GT(held, 5);
  EXPECT_GE(stopped_at_the_line, 5);  // at least the first of each queue
}

TEST(TrafficSimulatorTest, RejectsInvalidOptionsAndGraphsWithoutVehicleLanes) {
  TrafficOptions options;
  options.max_vehicles = options.min_vehicles - 1;
  EXPECT_EQ(SimulateTraffic(MiamiGraph(), "miami", options, 1, "x").status().code(),
            absl::StatusCode::kInvalidArgument);
  options = {};
  options.signal_share = 1.5;
  EXPECT_EQ(SimulateTraffic(MiamiGraph(), "miami", options, 1, "x").status().code(),
            absl::StatusCode::kInvalidArgument);
  RoadGraph bike_only = StraightApproach();
  for (RoadLane& lane : bike_only.lanes) lane.use = LaneUse::kBike;
  EXPECT_EQ(SimulateTraffic(bike_only, "miami", {}, 1, "x").status().code(),
            absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace hivt::traffic
