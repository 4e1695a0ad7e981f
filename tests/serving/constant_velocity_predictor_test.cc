#include "serving/constant_velocity_predictor.h"

#include <gtest/gtest.h>

#include "support/scene_builders.h"

namespace hivt::serving {
namespace {

using hivt::testing::ValidScene;

TEST(ConstantVelocityPredictorTest, MostProbableModeContinuesTheStraightLine) {
  ConstantVelocityPredictor predictor;
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor.Predict({ValidScene()});
  ASSERT_TRUE(result.ok());
  const scene::AgentForecast& focal = (*result)[0].agents[0];
  ASSERT_EQ(focal.modes.size(), 6u);
  // 10 m/s east, at x = 100 + 10 m/s * 4.9 s = 149 now: 1 m per step.
  const scene::ForecastMode& best = focal.modes[0];
  ASSERT_EQ(best.points_m.size(), 60u);
  EXPECT_NEAR(best.points_m[0][0], 150.0, 1e-9);
  EXPECT_NEAR(best.points_m[59][0], 209.0, 1e-9);
  EXPECT_NEAR(best.points_m[59][1], 200.0, 1e-9);
  EXPECT_NEAR(focal.heading_rad, 0.0, 1e-12);
}

TEST(ConstantVelocityPredictorTest, ModesAreRankedAndProbabilitiesSumToOneForEveryK) {
  ConstantVelocityPredictor predictor;
  for (int k = 1; k <= 6; ++k) {
    scene::SceneInput scene = ValidScene();
    scene.num_modes = k;
    scene.horizon_steps = 30;
    absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor.Predict({scene});
    ASSERT_TRUE(result.ok());
    for (const scene::AgentForecast& agent : (*result)[0].agents) {
      ASSERT_EQ(agent.modes.size(), static_cast<size_t>(k));
      double total = 0.0;
      for (size_t r = 0; r < agent.modes.size(); ++r) {
        total += agent.modes[r].probability;
        EXPECT_EQ(agent.modes[r].points_m.size(), 30u);
        if (r > 0) {
          EXPECT_LE(agent.modes[r].probability, agent.modes[r - 1].probability);
        }
      }
      EXPECT_NEAR(total, 1.0, 1e-12) << "k=" << k;
    }
  }
}

TEST(ConstantVelocityPredictorTest, ReportsContextAgentsAsNotForecast) {
  scene::SceneInput scene = ValidScene();
  scene.agents[1].object_type = scene::ObjectType::kStatic;
  ConstantVelocityPredictor predictor;
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor.Predict({scene});
  ASSERT_TRUE(result.ok());
  ASSERT_EQ((*result)[0].agents.size(), 1u);
  EXPECT_EQ((*result)[0].not_forecast_track_ids, std::vector<std::string>{"other"});
}

TEST(ConstantVelocityPredictorTest, FlagsAFallbackWhenAMapWasRequested) {
  scene::SceneInput scene = ValidScene();
  scene.map_source = scene::MapSource::kHd;
  ConstantVelocityPredictor predictor;
  absl::StatusOr<std::vector<scene::SceneForecast>> result = predictor.Predict({scene});
  ASSERT_TRUE(result.ok());
  EXPECT_TRUE((*result)[0].fallback);
  EXPECT_EQ((*result)[0].map_source_used, scene::MapSource::kNone);
}

}  // namespace
}  // namespace hivt::serving
