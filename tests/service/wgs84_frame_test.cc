// WGS84 scenes at the edge: real scenes sent in WGS84 reach the core in their city frame, and
// their forecasts come back in WGS84.
#include "service/wgs84_frame.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "common/error_reason.h"
#include "common/paths.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
#include "service/proto_convert.h"
#include "serving/constant_velocity_predictor.h"

namespace hivt::service {
namespace {

// The WGS84 ellipsoid's radii of curvature: metres per radian of latitude (meridional) and, times
// cos(latitude), of longitude (prime vertical).
struct Radii {
  double meridional_m;
  double prime_vertical_m;
};

Radii RadiiAt(double lat_deg) {
  constexpr double kA = 6'378'137.0;
  constexpr double kE2 = 0.0066943799901413165;
  const double s = std::sin(lat_deg * M_PI / 180.0);
  const double w = 1.0 - kE2 * s * s;
  return Radii{kA * (1.0 - kE2) / std::pow(w, 1.5), kA / std::sqrt(w)};
}

// Ground metres east and north from `from` to `to`, a few metres apart (ENU, first order).
std::array<double, 2> EnuM(geo::LonLat from, geo::LonLat to) {
  const double mid_lat_deg = (from.lat_deg + to.lat_deg) / 2.0;
  const Radii radii = RadiiAt(mid_lat_deg);
  return {(to.lon_deg - from.lon_deg) * M_PI / 180.0 * radii.prime_vertical_m *
              std::cos(mid_lat_deg * M_PI / 180.0),
          (to.lat_deg - from.lat_deg) * M_PI / 180.0 * radii.meridional_m};
}

geo::LonLat ToWgs84(geo::CityFrame& frame, double x_m, double y_m) {
  absl::StatusOr<geo::LonLat> wgs84 = frame.ToWgs84(geo::CityPoint{x_m, y_m});
  EXPECT_TRUE(wgs84.ok()) << wgs84.status();
  return wgs84.ok() ? *wgs84 : geo::LonLat{};
}

// A bundled AV2 scene as the client sends it, in its city frame.
v1::PredictRequest CitySceneRequest(const std::string& scene_dir) {
  absl::StatusOr<scene::ScenarioFile> scenario =
      scene::ReadScenarioCsv(SourceDir() / "data/scenes" / scene_dir / "scenario.csv");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, {});
  EXPECT_TRUE(scene.ok()) << scene.status();
  v1::PredictRequest request;
  *request.add_scenes() = *scene;
  return request;
}

// The same request in WGS84, converted by the caller's own means: positions through CityFrame,
// headings and velocities by mapping a short step of the city-frame motion to lon/lat and
// measuring it on the ellipsoid (independent of the grid factors under test).
v1::PredictRequest ToWgs84Request(v1::PredictRequest request) {
  for (v1::Scene& scene : *request.mutable_scenes()) {
    absl::StatusOr<scene::City> city = CityFromProto(scene.city(), "city");
    EXPECT_TRUE(city.ok());
    absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame =
        geo::CityFrame::Create(scene::CityCode(*city));
    EXPECT_TRUE(frame.ok()) << frame.status();
    scene.set_frame(v1::COORDINATE_FRAME_WGS84);
    for (v1::Agent& agent : *scene.mutable_agents()) {
      for (v1::AgentState& state : *agent.mutable_states()) {
        if (!state.valid()) continue;
        const geo::LonLat here = ToWgs84(**frame, state.x(), state.y());
        if (state.has_heading_rad()) {
          const std::array<double, 2> step =
              EnuM(here, ToWgs84(**frame, state.x() + std::cos(state.heading_rad()),
                                 state.y() + std::sin(state.heading_rad())));
          state.set_heading_rad(std::atan2(step[1], step[0]));
        }
        const double speed_mps = std::hypot(state.velocity_x_mps(), state.velocity_y_mps());
        if (state.has_velocity_x_mps() && state.has_velocity_y_mps() && speed_mps > 0.0) {
          // A 1 m step along the velocity, measured on the ground, times the speed.
          const std::array<double, 2> step =
              EnuM(here, ToWgs84(**frame, state.x() + state.velocity_x_mps() / speed_mps,
                                 state.y() + state.velocity_y_mps() / speed_mps));
          state.set_velocity_x_mps(step[0] * speed_mps);
          state.set_velocity_y_mps(step[1] * speed_mps);
        }
        state.set_x(here.lon_deg);
        state.set_y(here.lat_deg);
      }
    }
  }
  return request;
}

constexpr char kMiamiScene[] = "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000";
constexpr char kAustinScene[] = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";

TEST(Wgs84FrameTest, RealScenesSentInWgs84ReachTheCoreInTheirCityFrameWithinOneCentimetre) {
  for (const char* scene_dir : {kMiamiScene, kAustinScene}) {
    const v1::PredictRequest city_request = CitySceneRequest(scene_dir);
    absl::StatusOr<std::vector<scene::SceneInput>> expected = FromProto(city_request);
    ASSERT_TRUE(expected.ok()) << expected.status();
    std::vector<ResponseFrame> frames;
    absl::StatusOr<std::vector<scene::SceneInput>> converted =
        FromProto(ToWgs84Request(city_request), &frames);
    ASSERT_TRUE(converted.ok()) << converted.status();
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_TRUE(frames[0].wgs84);
    const scene::SceneInput& want = (*expected)[0];
    const scene::SceneInput& got = (*converted)[0];
    ASSERT_EQ(got.agents.size(), want.agents.size());
    int checked = 0;
    double max_heading_turn_rad = 0.0;
    for (size_t a = 0; a < want.agents.size(); ++a) {
      ASSERT_EQ(got.agents[a].history.size(), want.agents[a].history.size());
      for (size_t t = 0; t < want.agents[a].history.size(); ++t) {
        const scene::AgentState& w = want.agents[a].history[t];
        const scene::AgentState& g = got.agents[a].history[t];
        ASSERT_EQ(g.valid, w.valid);
        if (!w.valid) continue;
        ++checked;
        ASSERT_LT(std::hypot(g.x_m - w.x_m, g.y_m - w.y_m), 0.01) << scene_dir << " " << a << t;
        ASSERT_EQ(g.heading_rad.has_value(), w.heading_rad.has_value());
        if (w.heading_rad) {
          // 1e-6 rad: the test's own first-order ENU step; the convergence itself is ~1e-2.
          EXPECT_NEAR(std::remainder(*g.heading_rad - *w.heading_rad, 2 * M_PI), 0.0, 1e-6)
              << scene_dir << " agent " << a << " state " << t;
        }
        if (w.velocity_x_mps && w.velocity_y_mps) {
          const double speed = std::hypot(*w.velocity_x_mps, *w.velocity_y_mps);
          // The scale factor matters here: grid and ground metres differ by up to 4e-4.
          EXPECT_NEAR(*g.velocity_x_mps, *w.velocity_x_mps, 1e-6 * speed + 1e-12);
          EXPECT_NEAR(*g.velocity_y_mps, *w.velocity_y_mps, 1e-6 * speed + 1e-12);
        }
      }
      const scene::AgentState& now = want.agents[a].history.back();
      if (now.valid) {
        ASSERT_EQ(frames[0].factors_now.count(want.agents[a].track_id), 1u);
        max_heading_turn_rad =
            std::max(max_heading_turn_rad,
                     std::abs(frames[0].factors_now.at(want.agents[a].track_id).convergence_rad));
      }
    }
    EXPECT_GT(checked, 1000) << scene_dir;
    // Not a no-op: without the convergence the headings above would be off by this much.
    EXPECT_GT(max_heading_turn_rad, 1e-3) << scene_dir;
  }
}

TEST(Wgs84FrameTest, ForecastsOfWgs84ScenesAreTheCityFrameForecastsInWgs84) {
  const v1::PredictRequest city_request = CitySceneRequest(kMiamiScene);
  serving::ConstantVelocityPredictor predictor;
  std::vector<ResponseFrame> city_frames;
  absl::StatusOr<std::vector<scene::SceneInput>> city_scenes =
      FromProto(city_request, &city_frames);
  ASSERT_TRUE(city_scenes.ok()) << city_scenes.status();
  absl::StatusOr<std::vector<scene::SceneForecast>> city_forecasts =
      predictor.Predict(*city_scenes);
  ASSERT_TRUE(city_forecasts.ok()) << city_forecasts.status();
  v1::SceneForecast city_out;
  ASSERT_TRUE(ToProto((*city_forecasts)[0], city_frames[0], &city_out).ok());

  std::vector<ResponseFrame> frames;
  absl::StatusOr<std::vector<scene::SceneInput>> scenes =
      FromProto(ToWgs84Request(city_request), &frames);
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  absl::StatusOr<std::vector<scene::SceneForecast>> forecasts = predictor.Predict(*scenes);
  ASSERT_TRUE(forecasts.ok()) << forecasts.status();
  v1::SceneForecast out;
  ASSERT_TRUE(ToProto((*forecasts)[0], frames[0], &out).ok());

  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create("MIA");
  ASSERT_TRUE(frame.ok()) << frame.status();
  ASSERT_GT(out.agents_size(), 10);
  ASSERT_EQ(out.agents_size(), city_out.agents_size());
  for (int a = 0; a < out.agents_size(); ++a) {
    const v1::AgentForecast& got = out.agents(a);
    const v1::AgentForecast& want = city_out.agents(a);
    ASSERT_EQ(got.track_id(), want.track_id());
    const geo::GridFactors& factors = frames[0].factors_now.at(got.track_id());
    // The forecast's heading comes from positions that went through PROJ and back (~1e-9 m).
    EXPECT_NEAR(std::remainder(got.heading_rad() - (want.heading_rad() - factors.convergence_rad),
                               2 * M_PI),
                0.0, 1e-6)
        << got.track_id();
    EXPECT_LE(std::abs(got.heading_rad()), M_PI);
    ASSERT_EQ(got.trajectories_size(), want.trajectories_size());
    for (int k = 0; k < got.trajectories_size(); ++k) {
      EXPECT_EQ(got.trajectories(k).probability(), want.trajectories(k).probability());
      ASSERT_EQ(got.trajectories(k).points_size(), want.trajectories(k).points_size());
      for (int p = 0; p < got.trajectories(k).points_size(); ++p) {
        const v1::TrajectoryPoint& g = got.trajectories(k).points(p);
        const v1::TrajectoryPoint& w = want.trajectories(k).points(p);
        const geo::LonLat expected = ToWgs84(**frame, w.x(), w.y());
        ASSERT_NEAR(g.x(), expected.lon_deg, 1e-7) << got.track_id() << " mode " << k << " " << p;
        ASSERT_NEAR(g.y(), expected.lat_deg, 1e-7) << got.track_id() << " mode " << k << " " << p;
        EXPECT_NEAR(g.scale_longitudinal_m(), w.scale_longitudinal_m() / factors.scale, 1e-9);
        EXPECT_NEAR(g.scale_lateral_m(), w.scale_lateral_m() / factors.scale, 1e-9);
      }
    }
  }
}

// A scene of one pedestrian standing near the Pittsburgh origin for three steps, in WGS84.
v1::PredictRequest PittsburghWgs84Request() {
  v1::PredictRequest request;
  v1::Scene* scene = request.add_scenes();
  scene->set_scene_id("s");
  scene->set_city(v1::CITY_PITTSBURGH);
  scene->set_frame(v1::COORDINATE_FRAME_WGS84);
  for (int i = 0; i < 4; ++i) {
    v1::Agent* agent = scene->add_agents();
    agent->set_track_id("a" + std::to_string(i));
    agent->set_object_type(v1::OBJECT_TYPE_PEDESTRIAN);
    for (int t = 0; t < 50; ++t) {
      v1::AgentState* state = agent->add_states();
      state->set_valid(true);
      state->set_x(-80.0129 + 1e-6 * t);
      state->set_y(40.4417 + 1e-5 * i);
    }
  }
  return request;
}

void ExpectInvalid(const v1::PredictRequest& request, const std::string& field,
                   const std::string& what) {
  const absl::Status status = FromProto(request).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_NE(status.message().find(field + ": " + what), std::string::npos) << status;
}

TEST(Wgs84FrameTest, BadLatitudeOrLongitudeIsInvalidArgumentNamingTheField) {
  const std::string state = "scenes[0].agents[3].states[49]";
  v1::PredictRequest request = PittsburghWgs84Request();
  ASSERT_TRUE(FromProto(request).ok());
  v1::AgentState* now = request.mutable_scenes(0)->mutable_agents(3)->mutable_states(49);
  now->set_y(95.0);
  ExpectInvalid(request, state + ".y", "latitude 95 outside [-90, 90]");
  now->set_y(40.4417);
  now->set_x(-200.0);
  ExpectInvalid(request, state + ".x", "longitude -200 outside [-180, 180]");
  now->set_x(std::nan(""));
  ExpectInvalid(request, state + ".x", "not finite");
  // Swapped: (40.44, -80.01) is a valid point in the Southern Ocean.
  now->set_x(40.4417);
  now->set_y(-80.0129);
  ExpectInvalid(request, state, "lon 40.4417, lat -80.0129 ");
  // In range and convertible, but in another city (Miami for a Pittsburgh scene).
  now->set_x(-80.1966);
  now->set_y(25.7745);
  ExpectInvalid(request, state, "lon -80.1966, lat 25.7745 lies ");
  const absl::Status status = FromProto(request).status();
  EXPECT_NE(status.message().find("km from the PIT city frame origin; a WGS84 scene must lie "
                                  "within 100 km of its city"),
            std::string::npos)
      << status;
  EXPECT_EQ(ReasonOf(status), ErrorReason::kInvalidHistory);
  // An invalid state's coordinates are ignored, as in the city frame.
  now->set_valid(false);
  EXPECT_TRUE(FromProto(request).ok());
}

TEST(Wgs84FrameTest, EachThreadKeepsOneCityFramePerCity) {
  absl::StatusOr<geo::CityFrame*> first = ThreadCityFrame(scene::City::kMiami);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ(*ThreadCityFrame(scene::City::kMiami), *first);
  EXPECT_EQ((*first)->Params().code, "MIA");
  EXPECT_NE(*ThreadCityFrame(scene::City::kPittsburgh), *first);
  geo::CityFrame* other_thread = nullptr;
  std::thread([&other_thread] { other_thread = *ThreadCityFrame(scene::City::kMiami); }).join();
  EXPECT_NE(other_thread, *first);
}

TEST(Wgs84FrameTest, PrintsTheCostOfConvertingARealScene) {
  // Prints, never asserts (sanitizer builds are slow): FromProto of the largest bundled scene in
  // both frames, and the WGS84 forecast's way back, after a warm-up that makes the CityFrame.
  const v1::PredictRequest city_request = CitySceneRequest(kMiamiScene);
  const v1::PredictRequest wgs84_request = ToWgs84Request(city_request);
  std::vector<ResponseFrame> frames;
  ASSERT_TRUE(FromProto(wgs84_request, &frames).ok());
  int states = 0;
  for (const v1::Agent& agent : wgs84_request.scenes(0).agents()) {
    for (const v1::AgentState& state : agent.states()) states += state.valid() ? 1 : 0;
  }
  auto seconds_per_call = [](auto&& call) {
    constexpr int kRuns = 20;
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < kRuns; ++i) call();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / kRuns;
  };
  const double city_s = seconds_per_call([&] { (void)FromProto(city_request); });
  const double wgs84_s = seconds_per_call([&] { (void)FromProto(wgs84_request, &frames); });
  serving::ConstantVelocityPredictor predictor;
  const std::vector<scene::SceneForecast> forecasts = *predictor.Predict(*FromProto(city_request));
  int points = 0;
  for (const scene::AgentForecast& agent : forecasts[0].agents) {
    for (const scene::ForecastMode& mode : agent.modes) {
      points += static_cast<int>(mode.points_m.size());
    }
  }
  const double out_city_s = seconds_per_call([&] {
    v1::SceneForecast out;
    ToProto(forecasts[0], &out);
  });
  const double out_wgs84_s = seconds_per_call([&] {
    v1::SceneForecast out;
    (void)ToProto(forecasts[0], frames[0], &out);
  });
  std::printf(
      "WGS84 scene in: %d valid states, FromProto %.3f ms (city frame %.3f ms): %.3f us per "
      "state\nWGS84 forecast out: %d points, ToProto %.3f ms (city frame %.3f ms): %.3f us per "
      "point\n",
      states, wgs84_s * 1e3, city_s * 1e3, (wgs84_s - city_s) / states * 1e6, points,
      out_wgs84_s * 1e3, out_city_s * 1e3, (out_wgs84_s - out_city_s) / points * 1e6);
}

}  // namespace
}  // namespace hivt::service
