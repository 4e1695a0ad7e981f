// hivt-client replay's frame builder (a scenario as a session's open, replay frames and live
// frames, and as the unary scenes of the same frames) and its report's counts.
#include "replay.h"

#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>

namespace hivt::client {
namespace {

constexpr const char* kHeader =
    "observed,track_id,object_type,object_category,timestep,position_x,position_y,heading,"
    "velocity_x,velocity_y,scenario_id,focal_track_id,city,start_timestamp,end_timestamp,"
    "num_timestamps\n";

// Rows of one track at steps first..last, at x = step, with a heading unless `heading` is false.
std::string TrackRows(const std::string& id, const std::string& type, int category, int first,
                      int last, bool heading = true) {
  std::string rows;
  for (int step = first; step <= last; ++step) {
    absl::StrAppend(&rows, "True,", id, ",", type, ",", category, ",", step, ",", step, ",0,",
                    heading ? "0.5" : "", ",10,0,scene-1,F,pittsburgh,0,0,110\n");
  }
  return rows;
}

// F focal and AV throughout, S scored at steps 40-59 only, O unscored from step 60 on.
scene::ScenarioFile Scenario() {
  absl::StatusOr<scene::ScenarioFile> scenario = scene::ParseScenarioCsv(
      std::string(kHeader) + TrackRows("F", "vehicle", 3, 0, 109) +
          TrackRows("AV", "vehicle", 1, 0, 109) + TrackRows("S", "pedestrian", 2, 40, 59) +
          TrackRows("O", "cyclist", 1, 60, 109, /*heading=*/false),
      "replay.csv");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  return *scenario;
}

ReplayScene SceneWithMap() {
  ReplayScene replay_scene;
  replay_scene.path = "replay.csv";
  replay_scene.scenario = Scenario();
  replay_scene.hd_map_json = "{\"lane_segments\": {}}";
  return replay_scene;
}

std::vector<std::string> TrackIds(const v1::SessionFrame& frame) {
  std::vector<std::string> ids;
  for (const v1::TrackedObject& object : frame.objects()) ids.push_back(object.track_id());
  return ids;
}

const v1::TrackedObject& Object(const v1::SessionFrame& frame, const std::string& id) {
  for (const v1::TrackedObject& object : frame.objects()) {
    if (object.track_id() == id) return object;
  }
  ADD_FAILURE() << "no " << id;
  return frame.objects(0);
}

TEST(ReplayTest, TheOpenCarriesTheFirstFiftyStepsAndTheMapAndSixtyLiveFramesFollow) {
  const SessionScript script = BuildSessionScript(SceneWithMap(), 100);
  ASSERT_EQ(script.open.replay_frames_size(), 50);
  ASSERT_EQ(script.live_frames.size(), 60u);
  for (int step = 0; step < 50; ++step) {
    EXPECT_EQ(script.open.replay_frames(step).timestamp_ns(), kReplayBaseNs + step * kStepNs);
  }
  for (int k = 0; k < 60; ++k) {
    EXPECT_EQ(script.live_frames[k].timestamp_ns(), kReplayBaseNs + (50 + k) * kStepNs);
  }
  const v1::Scene& scene = script.open.scene();
  EXPECT_EQ(scene.scene_id(), "scene-1");
  EXPECT_EQ(scene.city(), v1::CITY_PITTSBURGH);
  EXPECT_EQ(scene.agents_size(), 0);
  EXPECT_EQ(scene.map_source(), v1::MAP_SOURCE_HD);
  EXPECT_EQ(scene.hd_map().av2_map_json(), "{\"lane_segments\": {}}");
  EXPECT_EQ(script.open.frame_deadline_ms(), 100);
}

TEST(ReplayTest, WithoutAMapTheOpenLeavesTheMapSourceToTheServer) {
  ReplayScene replay_scene = SceneWithMap();
  replay_scene.hd_map_json.clear();
  const SessionScript script = BuildSessionScript(replay_scene, 100);
  EXPECT_FALSE(script.open.scene().has_hd_map());
  EXPECT_EQ(script.open.scene().map_source(), v1::MAP_SOURCE_AUTO);
}

TEST(ReplayTest, AFrameHoldsTheAgentsObservedAtItsStep) {
  const SessionScript script = BuildSessionScript(SceneWithMap(), 100);
  using Ids = std::vector<std::string>;
  EXPECT_EQ(TrackIds(script.open.replay_frames(0)), (Ids{"F", "AV"}));
  EXPECT_EQ(TrackIds(script.open.replay_frames(45)), (Ids{"F", "AV", "S"}));
  EXPECT_EQ(TrackIds(script.live_frames[9]), (Ids{"F", "AV", "S"}));     // step 59
  EXPECT_EQ(TrackIds(script.live_frames[10]), (Ids{"F", "AV", "O"}));    // step 60
  EXPECT_EQ(TrackIds(script.live_frames[59]), (Ids{"F", "AV", "O"}));    // step 109
  const v1::TrackedObject& focal = Object(script.live_frames[20], "F");  // step 70
  EXPECT_DOUBLE_EQ(focal.x(), 70.0);
  EXPECT_DOUBLE_EQ(focal.y(), 0.0);
  ASSERT_TRUE(focal.has_heading_rad());
  EXPECT_DOUBLE_EQ(focal.heading_rad(), 0.5);
  EXPECT_DOUBLE_EQ(focal.velocity_x_mps(), 10.0);
  EXPECT_FALSE(Object(script.live_frames[20], "O").has_heading_rad());
}

TEST(ReplayTest, ObjectsCarryTheirTypeAndTheScenarioRole) {
  const v1::SessionFrame frame = FrameAtStep(Scenario(), 45);
  EXPECT_EQ(Object(frame, "F").role(), v1::AGENT_ROLE_FOCAL);
  EXPECT_EQ(Object(frame, "AV").role(), v1::AGENT_ROLE_AV);
  EXPECT_EQ(Object(frame, "S").role(), v1::AGENT_ROLE_SCORED);
  EXPECT_EQ(Object(frame, "S").object_type(), v1::OBJECT_TYPE_PEDESTRIAN);
  const v1::SessionFrame later = FrameAtStep(Scenario(), 80);
  EXPECT_EQ(Object(later, "O").role(), v1::AGENT_ROLE_OTHER);
  EXPECT_EQ(Object(later, "O").object_type(), v1::OBJECT_TYPE_CYCLIST);
}

TEST(ReplayTest, AUnarySceneHoldsTheFiftyStepsEndingAtItsFrame) {
  absl::StatusOr<v1::Scene> scene = UnarySceneAtStep(Scenario(), 70);
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_FALSE(scene->has_hd_map());
  ASSERT_EQ(scene->agents_size(), 4);  // S was last seen at step 59, inside steps 21-70
  for (const v1::Agent& agent : scene->agents()) {
    ASSERT_EQ(agent.states_size(), 50) << agent.track_id();
    if (agent.track_id() == "F") {
      EXPECT_EQ(agent.role(), v1::AGENT_ROLE_FOCAL);
      EXPECT_DOUBLE_EQ(agent.states(0).x(), 21.0);
      EXPECT_DOUBLE_EQ(agent.states(49).x(), 70.0);
    }
    if (agent.track_id() == "S") {
      EXPECT_TRUE(agent.states(38).valid());  // step 59
      EXPECT_FALSE(agent.states(39).valid());
    }
  }
  absl::StatusOr<v1::Scene> last = UnarySceneAtStep(Scenario(), 109);
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_EQ(last->agents_size(), 3);  // steps 60-109: S is gone
  EXPECT_FALSE(UnarySceneAtStep(Scenario(), 110).ok());
}

TEST(ReplayTest, TheSummaryCountsAnswersMissesSkipsAndRefusals) {
  ReplayRecorder recorder(/*deadline_ms=*/100);
  for (int i = 0; i < 6; ++i) recorder.RecordSent();
  StageTimesMs stages;
  stages.features = 2.0;
  stages.queue = 1.0;
  stages.forward = 10.0;
  stages.decode = 1.0;
  stages.server_total = 15.0;
  recorder.RecordAnswer(0, 50.0, 0, stages);
  recorder.RecordAnswer(0, 150.0, 1, stages);  // late, after one skipped frame
  recorder.RecordAnswer(static_cast<int>(grpc::StatusCode::DEADLINE_EXCEEDED), 0.0, 0, {},
                        "deadline_exceeded: the frame's deadline passed first");
  recorder.RecordAnswer(static_cast<int>(grpc::StatusCode::RESOURCE_EXHAUSTED), 0.0, 0, {});
  const nlohmann::json summary = recorder.Summary({{"mode", "session"}});
  EXPECT_EQ(summary["mode"], "session");
  const nlohmann::json& frames = summary["frames"];
  EXPECT_EQ(frames["sent"], 6);
  EXPECT_EQ(frames["answered"], 4);
  EXPECT_EQ(frames["ok"], 2);
  EXPECT_EQ(frames["in_time"], 1);
  EXPECT_EQ(frames["late"], 1);
  EXPECT_EQ(frames["deadline_misses"], 2);
  EXPECT_EQ(frames["skipped"], 1);
  EXPECT_EQ(frames["unanswered"], 1);
  EXPECT_EQ(frames["refused"]["DEADLINE_EXCEEDED"], 1);
  EXPECT_EQ(frames["refused"]["RESOURCE_EXHAUSTED"], 1);
  EXPECT_EQ(frames["first_refusal"]["DEADLINE_EXCEEDED"],
            "deadline_exceeded: the frame's deadline passed first");
  EXPECT_NEAR(frames["in_time_pct"].get<double>(), 100.0 / 6.0, 1e-9);
  EXPECT_EQ(summary["connection_errors"], 0);
  EXPECT_DOUBLE_EQ(summary["latency_ms"]["p50"].get<double>(), 50.0);
  EXPECT_DOUBLE_EQ(summary["latency_ms"]["max"].get<double>(), 150.0);
  const nlohmann::json& rows = summary["stages_ms"];
  ASSERT_EQ(rows.size(), 6u);
  EXPECT_EQ(rows[0]["stage"], "features");
  EXPECT_DOUBLE_EQ(rows[2]["stats"]["mean"].get<double>(), 10.0);  // forward
  EXPECT_EQ(rows[5]["stage"], "other");
  EXPECT_DOUBLE_EQ(rows[5]["stats"]["p50"].get<double>(), 35.0);  // 50 - 15
  EXPECT_DOUBLE_EQ(rows[5]["stats"]["max"].get<double>(), 135.0);
}

TEST(ReplayTest, StageTimesGroupTheServerTimings) {
  v1::StageTimings timings;
  timings.set_validate_seconds(0.0005);
  timings.set_map_lookup_seconds(0.001);
  timings.set_preprocess_seconds(0.002);
  timings.set_queue_seconds(0.003);
  timings.set_model_seconds(0.010);
  timings.set_postprocess_seconds(0.0015);
  timings.set_total_seconds(0.018);
  const StageTimesMs ms = StageTimesOf(timings);
  EXPECT_DOUBLE_EQ(ms.features, 3.0);
  EXPECT_DOUBLE_EQ(ms.queue, 3.0);
  EXPECT_DOUBLE_EQ(ms.forward, 10.0);
  EXPECT_DOUBLE_EQ(ms.decode, 1.5);
  EXPECT_DOUBLE_EQ(ms.server_total, 18.0);
}

}  // namespace
}  // namespace hivt::client
