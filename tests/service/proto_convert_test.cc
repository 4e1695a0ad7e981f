#include "service/proto_convert.h"

#include <gtest/gtest.h>

#include "service/request_builders.h"

namespace hivt::service {
namespace {

// A pedestrian with a heading at its last step.
v1::PredictRequest OnePedestrianRequest() {
  v1::PredictRequest request = OneAgentRequest(v1::OBJECT_TYPE_PEDESTRIAN);
  request.mutable_scenes(0)->mutable_agents(0)->mutable_states(2)->set_heading_rad(0.5);
  return request;
}

void ExpectInvalid(const absl::Status& status, const std::string& field) {
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_NE(status.message().find(field + ": "), std::string::npos) << status;
}

TEST(ProtoConvertTest, TranslatesEveryField) {
  absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(OnePedestrianRequest());
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  const scene::SceneInput& scene = (*scenes)[0];
  EXPECT_EQ(scene.city, scene::City::kPittsburgh);
  EXPECT_EQ(scene.map_source, scene::MapSource::kAuto) << "unspecified means AUTO";
  EXPECT_EQ(scene.horizon_steps, 60) << "0 means 60";
  EXPECT_EQ(scene.num_modes, 6) << "0 means 6";
  ASSERT_EQ(scene.agents.size(), 1u);
  EXPECT_EQ(scene.agents[0].object_type, scene::ObjectType::kPedestrian);
  EXPECT_EQ(scene.agents[0].role, scene::AgentRole::kFocal);
  ASSERT_EQ(scene.agents[0].history.size(), 3u);
  EXPECT_EQ(scene.agents[0].history[2].y_m, 4.0);
  EXPECT_EQ(scene.agents[0].history[2].heading_rad, 0.5);
  EXPECT_FALSE(scene.agents[0].history[1].heading_rad.has_value());
}

TEST(ProtoConvertTest, RejectsAnUnspecifiedCity) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
  ExpectInvalid(FromProto(request).status(), "scenes[0].city");
}

TEST(ProtoConvertTest, RejectsAnUnknownCityNumber) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->set_city(static_cast<v1::City>(42));
  ExpectInvalid(FromProto(request).status(), "scenes[0].city");
}

TEST(ProtoConvertTest, RejectsAnUnspecifiedObjectType) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->mutable_agents(0)->set_object_type(v1::OBJECT_TYPE_UNSPECIFIED);
  ExpectInvalid(FromProto(request).status(), "scenes[0].agents[0].object_type");
}

TEST(ProtoConvertTest, RejectsAnUnknownObjectTypeNumber) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->mutable_agents(0)->set_object_type(static_cast<v1::ObjectType>(11));
  ExpectInvalid(FromProto(request).status(), "scenes[0].agents[0].object_type");
}

TEST(ProtoConvertTest, TranslatesWgs84ScenesIntoTheCityFrame) {
  v1::PredictRequest request = OnePedestrianRequest();
  v1::Scene* scene = request.mutable_scenes(0);
  scene->set_frame(v1::COORDINATE_FRAME_WGS84);
  // The Pittsburgh frame's origin, then 0.001 degrees (111 m) north per step.
  for (int t = 0; t < 3; ++t) {
    scene->mutable_agents(0)->mutable_states(t)->set_x(-80.01294377242584);
    scene->mutable_agents(0)->mutable_states(t)->set_y(40.44177902989321 + 0.001 * t);
  }
  std::vector<ResponseFrame> frames;
  absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(request, &frames);
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  const std::vector<scene::AgentState>& history = (*scenes)[0].agents[0].history;
  EXPECT_NEAR(history[0].x_m, 0.0, 1e-3);
  EXPECT_NEAR(history[0].y_m, 0.0, 1e-3);
  EXPECT_NEAR(history[2].y_m, 222.0, 1.0);
  // True north leans west of grid north here, 1 degree east of zone 17's central meridian: the
  // heading gains the grid convergence, about 1 degree * sin(40.4 degrees).
  EXPECT_NEAR(*history[2].heading_rad, 0.5 + 0.0113, 2e-4);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_TRUE(frames[0].wgs84);
  EXPECT_EQ(frames[0].city, scene::City::kPittsburgh);
  EXPECT_EQ(frames[0].factors_now.count("a"), 1u);
}

TEST(ProtoConvertTest, CityFrameScenesPassThroughAndAnswerInTheCityFrame) {
  std::vector<ResponseFrame> frames;
  ASSERT_TRUE(FromProto(OnePedestrianRequest(), &frames).ok());
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_FALSE(frames[0].wgs84);
  scene::SceneForecast forecast;
  scene::AgentForecast agent;
  agent.track_id = "a";
  agent.heading_rad = 0.25;
  agent.modes.push_back(scene::ForecastMode{1.0, {{1.0, 2.0}}, {{0.3, 0.2}}});
  forecast.agents.push_back(agent);
  v1::SceneForecast out;
  ASSERT_TRUE(ToProto(forecast, frames[0], &out).ok());
  EXPECT_EQ(out.agents(0).heading_rad(), 0.25);
  EXPECT_EQ(out.agents(0).trajectories(0).points(0).x(), 1.0);
  EXPECT_EQ(out.agents(0).trajectories(0).points(0).scale_longitudinal_m(), 0.3);
}

TEST(ProtoConvertTest, RejectsAnUnknownFrameNumber) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->set_frame(static_cast<v1::CoordinateFrame>(7));
  ExpectInvalid(FromProto(request).status(), "scenes[0].frame");
}

TEST(ProtoConvertTest, ForecastKeepsRankOrderPointsAndScales) {
  scene::SceneForecast forecast;
  forecast.scene_id = "s";
  forecast.map_source_used = scene::MapSource::kHd;
  scene::AgentForecast agent;
  agent.track_id = "a";
  scene::ForecastMode mode;
  mode.probability = 1.0;
  mode.points_m = {{1.0, 2.0}};
  mode.scales_m = {{0.3, 0.2}};
  agent.modes.push_back(mode);
  forecast.agents.push_back(agent);
  v1::SceneForecast out;
  ToProto(forecast, &out);
  EXPECT_EQ(out.map_source_used(), v1::MAP_SOURCE_HD);
  ASSERT_EQ(out.agents(0).trajectories(0).points_size(), 1);
  EXPECT_EQ(out.agents(0).trajectories(0).points(0).y(), 2.0);
  EXPECT_EQ(out.agents(0).trajectories(0).points(0).scale_lateral_m(), 0.2);
}

}  // namespace
}  // namespace hivt::service
