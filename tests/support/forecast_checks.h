// The checks every integration test makes of a forecast over the wire.
#pragma once

#include <cmath>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "hivt/v1/prediction_service.pb.h"

namespace hivt::testing {

// Every agent has `modes` trajectories of `steps` finite points with positive scales, ranked by
// probability, probabilities summing to 1, and a first point within `max_first_step_m` of the
// agent's last state in `scene` (city frame).
inline void ExpectRankedFiniteForecasts(const v1::Scene& scene, const v1::SceneForecast& forecast,
                                        int modes, int steps, double max_first_step_m) {
  std::map<std::string, const v1::Agent*> inputs;
  for (const v1::Agent& agent : scene.agents()) inputs[agent.track_id()] = &agent;
  for (const v1::AgentForecast& agent : forecast.agents()) {
    ASSERT_EQ(agent.trajectories_size(), modes) << agent.track_id();
    double total = 0.0;
    for (int r = 0; r < modes; ++r) {
      const v1::Trajectory& trajectory = agent.trajectories(r);
      total += trajectory.probability();
      if (r > 0) {
        EXPECT_LE(trajectory.probability(), agent.trajectories(r - 1).probability());
      }
      ASSERT_EQ(trajectory.points_size(), steps) << agent.track_id();
      for (const v1::TrajectoryPoint& point : trajectory.points()) {
        ASSERT_TRUE(std::isfinite(point.x()) && std::isfinite(point.y())) << agent.track_id();
        ASSERT_GT(point.scale_longitudinal_m(), 0.0) << agent.track_id();
      }
    }
    EXPECT_NEAR(total, 1.0, 1e-6) << agent.track_id();
    ASSERT_EQ(inputs.count(agent.track_id()), 1u) << agent.track_id();
    const v1::AgentState& now = inputs.at(agent.track_id())->states().rbegin()[0];
    const v1::TrajectoryPoint& first = agent.trajectories(0).points(0);
    EXPECT_LT(std::hypot(first.x() - now.x(), first.y() - now.y()), max_first_step_m)
        << "forecasts start near the agent: " << agent.track_id();
  }
}

}  // namespace hivt::testing
