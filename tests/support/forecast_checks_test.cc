// The integration tests' forecast checks catch what they promise: a forecast that sets off away
// from the agent's direction of travel (a sign error in the decode rotation), a heading that is
// not the direction of travel, and a missing or implausible cross-track scale.
#include "support/forecast_checks.h"

#include <cmath>

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

namespace hivt::testing {
namespace {

constexpr double kHeading = 1.0;  // rad: far from 0, so that a mirrored rotation shows

// One agent moving at 10 m/s along kHeading in the city frame, now at (100, 200).
v1::Scene MovingAgentScene() {
  v1::Scene scene;
  scene.set_frame(v1::COORDINATE_FRAME_AV2_CITY);
  v1::Agent* agent = scene.add_agents();
  agent->set_track_id("car");
  for (int t = -4; t <= 0; ++t) {
    v1::AgentState* state = agent->add_states();
    state->set_valid(true);
    state->set_x(100.0 + std::cos(kHeading) * t);
    state->set_y(200.0 + std::sin(kHeading) * t);
  }
  return scene;
}

// Six modes along `direction` at 10 m/s, scales widening from 0.2 m; `lateral_scale` scales the
// cross-track ones.
v1::SceneForecast Forecast(double direction, double heading, double lateral_scale = 1.0) {
  v1::SceneForecast forecast;
  v1::AgentForecast* agent = forecast.add_agents();
  agent->set_track_id("car");
  agent->set_heading_rad(heading);
  for (int r = 0; r < 6; ++r) {
    v1::Trajectory* trajectory = agent->add_trajectories();
    trajectory->set_probability(r == 0 ? 0.5 : 0.1);
    for (int t = 1; t <= 60; ++t) {
      v1::TrajectoryPoint* point = trajectory->add_points();
      point->set_x(100.0 + std::cos(direction + 0.01 * r) * t);
      point->set_y(200.0 + std::sin(direction + 0.01 * r) * t);
      point->set_scale_longitudinal_m(0.2 + 0.05 * t);
      point->set_scale_lateral_m(lateral_scale * (0.1 + 0.02 * t));
    }
  }
  return forecast;
}

void CheckTrained(const v1::SceneForecast& forecast) {
  ExpectRankedFiniteForecasts(MovingAgentScene(), forecast, 6, 60, 5.0);
}

TEST(ForecastChecksTest, AForecastAlongTheDirectionOfTravelPasses) {
  CheckTrained(Forecast(kHeading, kHeading));
}

TEST(ForecastChecksTest, AMirroredRotationFails) {
  EXPECT_NONFATAL_FAILURE(CheckTrained(Forecast(-kHeading, kHeading)),
                          "heads where the agent moves");
}

TEST(ForecastChecksTest, AHeadingOtherThanTheDirectionOfTravelFails) {
  EXPECT_NONFATAL_FAILURE(CheckTrained(Forecast(kHeading, -kHeading)),
                          "the heading the scales refer to");
}

void CheckZeroLateralScale() { CheckTrained(Forecast(kHeading, kHeading, 0.0)); }
void CheckHugeLateralScale() { CheckTrained(Forecast(kHeading, kHeading, 1e6)); }

TEST(ForecastChecksTest, AZeroOrImplausibleCrossTrackScaleFails) {
  EXPECT_FATAL_FAILURE(CheckZeroLateralScale(), "scale_lateral_m");
  EXPECT_FATAL_FAILURE(CheckHugeLateralScale(), "scale_lateral_m");
}

TEST(ForecastChecksTest, TrainedScalesMustWidenWithTheHorizon) {
  v1::SceneForecast forecast = Forecast(kHeading, kHeading);
  v1::Trajectory* trajectory = forecast.mutable_agents(0)->mutable_trajectories(2);
  for (v1::TrajectoryPoint& point : *trajectory->mutable_points()) point.set_scale_lateral_m(0.5);
  EXPECT_NONFATAL_FAILURE(CheckTrained(forecast), "the cross-track scale widens");
}

TEST(ForecastChecksTest, UntrainedWeightsAreNotHeldToADirection) {
  // A 50 m first-step bound states untrained weights: their noise may head anywhere.
  ExpectRankedFiniteForecasts(MovingAgentScene(), Forecast(-kHeading, kHeading), 6, 60, 50.0);
}

}  // namespace
}  // namespace hivt::testing
