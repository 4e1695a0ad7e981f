// The checks every integration test makes of a forecast over the wire.
#pragma once

#include <cmath>
#include <map>
#include <optional>
#include <string>
#include <utility>

#include <gtest/gtest.h>

#include "hivt/v1/prediction_service.pb.h"

namespace hivt::testing {

struct ForecastChecks {
  int modes = 6;
  int steps = 60;
  // The first point lies this close to the agent's last state.
  double max_first_step_m = 5.0;
  // Trained weights: the most probable mode of an agent that moves sets off the way it moves,
  // and the scales widen from the first step to the last. Untrained weights forecast noise.
  bool trained = true;
};

// An agent moving at least this fast now (over its last 0.1 s) has a direction of travel.
inline constexpr double kMovingMps = 2.0;
// Scales beyond this (metres) are no forecast of a road user within 6 s.
inline constexpr double kMaxPlausibleScaleM = 1000.0;

namespace forecast_checks_internal {

constexpr double kPi = 3.14159265358979323846;

// b - a in metres east and north: as given in the city frame, on a local tangent plane in WGS84.
inline std::pair<double, double> EastNorthM(const v1::Scene& scene, double ax, double ay, double bx,
                                            double by) {
  if (scene.frame() != v1::COORDINATE_FRAME_WGS84) return {bx - ax, by - ay};
  constexpr double kMetresPerDegree = 111'195.0;
  return {(bx - ax) * kMetresPerDegree * std::cos(ay * kPi / 180.0), (by - ay) * kMetresPerDegree};
}

inline double AngleBetween(double ax, double ay, double bx, double by) {
  return std::abs(std::remainder(std::atan2(by, bx) - std::atan2(ay, ax), 2.0 * kPi));
}

// The agent's displacement over its last 0.1 s (east, north, metres), if both states are valid.
inline std::optional<std::pair<double, double>> LastDisplacement(const v1::Scene& scene,
                                                                 const v1::Agent& agent) {
  const int n = agent.states_size();
  if (n < 2 || !agent.states(n - 1).valid() || !agent.states(n - 2).valid()) return std::nullopt;
  const v1::AgentState& before = agent.states(n - 2);
  const v1::AgentState& now = agent.states(n - 1);
  return EastNorthM(scene, before.x(), before.y(), now.x(), now.y());
}

}  // namespace forecast_checks_internal

// Every agent has `modes` trajectories of `steps` finite points with positive, finite and
// plausible scales along and across its heading, ranked by probability, probabilities summing
// to 1, and a first point within `max_first_step_m` of the agent's last state in `scene`. For an
// agent moving at least kMovingMps now, the forecast's heading (which the scales refer to) is
// its direction of travel within 0.3 rad. With `trained`, also for such an agent the most
// probable mode's first second heads within 45 degrees of its direction of travel (a sign error
// in the decode rotation turns it away), and every scale at 6 s exceeds its first step's.
inline void ExpectPlausibleForecasts(const v1::Scene& scene, const v1::SceneForecast& forecast,
                                     const ForecastChecks& checks) {
  namespace internal = forecast_checks_internal;
  std::map<std::string, const v1::Agent*> inputs;
  for (const v1::Agent& agent : scene.agents()) inputs[agent.track_id()] = &agent;
  int moving_agents = 0;
  for (const v1::AgentForecast& agent : forecast.agents()) {
    ASSERT_EQ(agent.trajectories_size(), checks.modes) << agent.track_id();
    double total = 0.0;
    for (int r = 0; r < checks.modes; ++r) {
      const v1::Trajectory& trajectory = agent.trajectories(r);
      total += trajectory.probability();
      if (r > 0) {
        EXPECT_LE(trajectory.probability(), agent.trajectories(r - 1).probability());
      }
      ASSERT_EQ(trajectory.points_size(), checks.steps) << agent.track_id();
      for (const v1::TrajectoryPoint& point : trajectory.points()) {
        ASSERT_TRUE(std::isfinite(point.x()) && std::isfinite(point.y())) << agent.track_id();
        ASSERT_GT(point.scale_longitudinal_m(), 0.0) << agent.track_id();
        ASSERT_GT(point.scale_lateral_m(), 0.0) << agent.track_id();
        ASSERT_LT(point.scale_longitudinal_m(), kMaxPlausibleScaleM) << agent.track_id();
        ASSERT_LT(point.scale_lateral_m(), kMaxPlausibleScaleM) << agent.track_id();
      }
      if (checks.trained) {
        const v1::TrajectoryPoint& first = trajectory.points(0);
        const v1::TrajectoryPoint& last = trajectory.points(checks.steps - 1);
        EXPECT_GT(last.scale_longitudinal_m(), first.scale_longitudinal_m())
            << agent.track_id() << " mode " << r << ": the along-track scale widens";
        EXPECT_GT(last.scale_lateral_m(), first.scale_lateral_m())
            << agent.track_id() << " mode " << r << ": the cross-track scale widens";
      }
    }
    EXPECT_NEAR(total, 1.0, 1e-6) << agent.track_id();
    ASSERT_EQ(inputs.count(agent.track_id()), 1u) << agent.track_id();
    const v1::Agent& input = *inputs.at(agent.track_id());
    const v1::AgentState& now = input.states().rbegin()[0];
    const v1::TrajectoryPoint& first = agent.trajectories(0).points(0);
    const auto [first_east, first_north] =
        internal::EastNorthM(scene, now.x(), now.y(), first.x(), first.y());
    EXPECT_LT(std::hypot(first_east, first_north), checks.max_first_step_m)
        << "forecasts start near the agent: " << agent.track_id();

    const std::optional<std::pair<double, double>> moved = internal::LastDisplacement(scene, input);
    if (!moved || std::hypot(moved->first, moved->second) < kMovingMps * 0.1) continue;
    ++moving_agents;
    ASSERT_TRUE(std::isfinite(agent.heading_rad())) << agent.track_id();
    EXPECT_LT(internal::AngleBetween(moved->first, moved->second, std::cos(agent.heading_rad()),
                                     std::sin(agent.heading_rad())),
              0.3)
        << agent.track_id() << ": the heading the scales refer to is the direction of travel";
    if (checks.trained && checks.steps >= 10) {
      const v1::TrajectoryPoint& after_1s = agent.trajectories(0).points(9);
      const auto [east, north] =
          internal::EastNorthM(scene, now.x(), now.y(), after_1s.x(), after_1s.y());
      EXPECT_LT(internal::AngleBetween(moved->first, moved->second, east, north), internal::kPi / 4)
          << agent.track_id() << ": the most probable mode's first second heads where the agent "
          << "moves (moved " << moved->first << ", " << moved->second << " m in 0.1 s; forecast "
          << east << ", " << north << " m in 1 s)";
    }
  }
  if (checks.trained) {
    EXPECT_GT(moving_agents, 0) << "a scene without a moving agent checks no direction";
  }
}

// The form the integration tests call. A first step bound of at most 5 m states trained
// weights (ForecastChecks::trained); a looser one, untrained weights that forecast noise.
inline void ExpectRankedFiniteForecasts(const v1::Scene& scene, const v1::SceneForecast& forecast,
                                        int modes, int steps, double max_first_step_m) {
  ForecastChecks checks;
  checks.modes = modes;
  checks.steps = steps;
  checks.max_first_step_m = max_first_step_m;
  checks.trained = max_first_step_m <= 5.0;
  ExpectPlausibleForecasts(scene, forecast, checks);
}

}  // namespace hivt::testing
