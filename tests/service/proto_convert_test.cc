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
  absl::StatusOr<std::vector<scene::SceneInput>> scenes =
      FromProto(OnePedestrianRequest(), nullptr);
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
  ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].city");
}

TEST(ProtoConvertTest, RejectsAnUnknownCityNumber) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->set_city(static_cast<v1::City>(42));
  ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].city");
}

TEST(ProtoConvertTest, RejectsAnUnspecifiedObjectType) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->mutable_agents(0)->set_object_type(v1::OBJECT_TYPE_UNSPECIFIED);
  ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].agents[0].object_type");
}

TEST(ProtoConvertTest, RejectsAnUnknownObjectTypeNumber) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->mutable_agents(0)->set_object_type(static_cast<v1::ObjectType>(11));
  ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].agents[0].object_type");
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
  absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(request, nullptr, &frames);
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  const std::vector<scene::AgentState>& history = (*scenes)[0].agents[0].history;
  EXPECT_NEAR(history[0].x_m, 0.0, 1e-3);
  EXPECT_NEAR(history[0].y_m, 0.0, 1e-3);
  EXPECT_NEAR(history[2].y_m, 222.0, 1.0);
  // True north leans west of grid north here, 1 degree east of zone 17's central meridian: the
  // heading gains the grid convergence, about 1 degree * sin(40.4 degrees).
  EXPECT_NEAR(*history[2].heading_rad, 0.5 + 0.0113, 2e-4);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_TRUE(frames[0].caller.converts());
  EXPECT_EQ(frames[0].region, "PIT");
  EXPECT_EQ(frames[0].turn_now.count("a"), 1u);
}

TEST(ProtoConvertTest, CityFrameScenesPassThroughAndAnswerInTheCityFrame) {
  std::vector<ResponseFrame> frames;
  ASSERT_TRUE(FromProto(OnePedestrianRequest(), nullptr, &frames).ok());
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_FALSE(frames[0].caller.converts());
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
  ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].frame");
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

TEST(ProtoConvertTest, ARegionWithoutACityIsValidAndAnAv2CodeSetsItsCity) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
  request.mutable_scenes(0)->set_region("PIT");
  std::vector<ResponseFrame> frames;
  absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(request, nullptr, &frames);
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  EXPECT_EQ((*scenes)[0].city, scene::City::kPittsburgh);
  EXPECT_EQ((*scenes)[0].region, "PIT");
  EXPECT_EQ(frames[0].caller.kind, CallerFrame::Kind::kRegion) << "UNSPECIFIED with a region";
  EXPECT_EQ(frames[0].region, "PIT");
  EXPECT_EQ((*scenes)[0].agents[0].history[2].y_m, 4.0) << "no conversion";
}

TEST(ProtoConvertTest, AnUnspecifiedFrameWithACityIsTheAv2CityFrame) {
  CallerFrame caller;
  const v1::Scene scene = OnePedestrianRequest().scenes(0);
  ASSERT_TRUE(SceneSettingsFromProto(scene, "scenes[0]", &caller).ok());
  EXPECT_EQ(caller.kind, CallerFrame::Kind::kAv2City);
  EXPECT_FALSE(caller.converts());
}

TEST(ProtoConvertTest, TheRegionFrameWithoutARegionOrCityIsRefusedNamingTheRegion) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
  request.mutable_scenes(0)->set_frame(v1::COORDINATE_FRAME_REGION);
  ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].region");
  request.mutable_scenes(0)->set_city(v1::CITY_PITTSBURGH);
  EXPECT_TRUE(FromProto(request, nullptr).ok()) << "the city's region";
}

TEST(ProtoConvertTest, AMalformedRegionNameIsRefusedNamingTheRegion) {
  for (const char* name : {"Pittsburgh", "pit", "-x", "a/b"}) {
    v1::PredictRequest request = OnePedestrianRequest();
    request.mutable_scenes(0)->set_city(v1::CITY_UNSPECIFIED);
    request.mutable_scenes(0)->set_region(name);
    ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].region");
  }
}

TEST(ProtoConvertTest, ACityAndTheRegionOfAnotherCityAreRefused) {
  v1::PredictRequest request = OnePedestrianRequest();
  request.mutable_scenes(0)->set_region("MIA");
  ExpectInvalid(FromProto(request, nullptr).status(), "scenes[0].region");
  request.mutable_scenes(0)->set_region("PIT");
  EXPECT_TRUE(FromProto(request, nullptr).ok());
}

TEST(ProtoConvertTest, Wgs84AndLocalFramesNeedNeitherCityNorRegion) {
  v1::Scene scene = OnePedestrianRequest().scenes(0);
  scene.set_city(v1::CITY_UNSPECIFIED);
  CallerFrame caller;
  scene.set_frame(v1::COORDINATE_FRAME_WGS84);
  ASSERT_TRUE(SceneSettingsFromProto(scene, "scenes[0]", &caller).ok());
  EXPECT_EQ(caller.kind, CallerFrame::Kind::kWgs84);
  scene.set_frame(v1::COORDINATE_FRAME_LOCAL_UTM);
  scene.mutable_local_frame()->set_origin_mgrs("17TNE");
  absl::StatusOr<scene::SceneInput> settings = SceneSettingsFromProto(scene, "scenes[0]", &caller);
  ASSERT_TRUE(settings.ok()) << settings.status();
  EXPECT_EQ(caller.kind, CallerFrame::Kind::kLocalUtm);
  ASSERT_TRUE(caller.utm.has_value());
  EXPECT_EQ(caller.utm->utm_zone, 17);
  EXPECT_EQ(settings->city, std::nullopt);
  EXPECT_EQ(settings->region, "");
}

TEST(ProtoConvertTest, ARegionsStatusListsItsNameFrameBoxAndPolygon) {
  map::RegionStatus status;
  status.name = "bloomfield";
  status.frame.code = "bloomfield";
  status.frame.utm_zone = 17;
  status.frame.origin_easting_m = 588'500.0;
  status.frame.origin_northing_m = 4'479'000.0;
  status.frame.origin_lon_deg = -79.952;
  status.frame.origin_lat_deg = 40.463;
  status.area = map::AreaOfBox(map::LonLatBox{-79.96, 40.45, -79.94, 40.47});
  v1::Region out;
  ToProto(status, v1::MAP_SOURCE_OSM, &out);
  EXPECT_EQ(out.name(), "bloomfield");
  EXPECT_EQ(out.city(), v1::CITY_UNSPECIFIED);
  EXPECT_EQ(out.frame().utm_zone(), 17);
  EXPECT_EQ(out.frame().origin_easting_m(), 588'500.0);
  EXPECT_EQ(out.frame().origin_northing_m(), 4'479'000.0);
  EXPECT_EQ(out.frame().origin().lon_deg(), -79.952);
  EXPECT_EQ(out.frame().origin().lat_deg(), 40.463);
  EXPECT_EQ(out.bbox().min_lon_deg(), -79.96);
  EXPECT_EQ(out.bbox().max_lat_deg(), 40.47);
  ASSERT_EQ(out.polygon_size(), 4);
  EXPECT_EQ(out.polygon(2).lon_deg(), -79.94);
  EXPECT_EQ(out.polygon(2).lat_deg(), 40.47);

  status.name = "PIT";
  status.area.reset();
  v1::Region pit;
  ToProto(status, v1::MAP_SOURCE_OSM, &pit);
  EXPECT_EQ(pit.city(), v1::CITY_PITTSBURGH);
  EXPECT_FALSE(pit.has_bbox()) << "an extent not known yet";
  EXPECT_EQ(pit.polygon_size(), 0);
}

}  // namespace
}  // namespace hivt::service
