// Tests for scene/decode: parity with fixtures/metrics/*/decoded.csv, and the top-K, horizon and
// selection rules of preprocessing.md 10 on small outputs.
#include "scene/decode.h"

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "model/tensor_dict.h"
#include "scene/features_fixtures.h"
#include "scene/frame.h"
#include "support/fixture_paths.h"

namespace hivt::scene {
namespace {

using ::hivt::testing::FixturePath;

constexpr char kAv2Scene[] = "0a1e6f0a-1817-4a98-b02e-db8c9327d151";

// The metrics fixtures decode the data/av2 scene (25 nodes) from made-up model outputs.
class DecodeFixtureTest : public ::testing::TestWithParam<std::string> {
 protected:
  static void SetUpTestSuite() {
    if (!std::filesystem::exists(FixturePath("fixtures/metrics"))) return;
    absl::StatusOr<std::unique_ptr<testing::FixtureScene>> scene =
        testing::LoadFixtureScene(kAv2Scene);
    ASSERT_TRUE(scene.ok()) << scene.status();
    scene_ = scene->release();
  }
  static void TearDownTestSuite() {
    delete scene_;
    scene_ = nullptr;
  }
  void SetUp() override {
    if (scene_ == nullptr) {
      GTEST_SKIP() << "shared fixtures missing: " << FixturePath("fixtures/metrics");
    }
    absl::StatusOr<model::TensorDict> predictions =
        model::LoadTensorDict(FixturePath("fixtures/metrics/" + GetParam() + "/predictions.pt"));
    ASSERT_TRUE(predictions.ok()) << predictions.status();
    y_hat_ = *model::FindTensor(*predictions, "y_hat");
    pi_ = *model::FindTensor(*predictions, "pi");
  }

  static inline testing::FixtureScene* scene_ = nullptr;
  at::Tensor y_hat_;
  at::Tensor pi_;
};

TEST_P(DecodeFixtureTest, MatchesTheDecodedForecastsOfTheFixture) {
  absl::StatusOr<SceneForecast> forecast = DecodeScene(scene_->encoded.meta, y_hat_, pi_);
  ASSERT_TRUE(forecast.ok()) << forecast.status();
  absl::StatusOr<testing::CsvTable> decoded =
      testing::ReadCsv(FixturePath("fixtures/metrics/" + GetParam() + "/decoded.csv"));
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ASSERT_FALSE(decoded->rows.empty());
  for (size_t row = 0; row < decoded->rows.size(); ++row) {
    const int64_t node = decoded->Int(row, "node");
    const int64_t rank = decoded->Int(row, "rank");
    const int64_t k = decoded->Int(row, "k");
    const std::string& track_id = scene_->encoded.meta.nodes.at(node).track_id;
    const auto agent = std::find_if(forecast->agents.begin(), forecast->agents.end(),
                                    [&](const AgentForecast& a) { return a.track_id == track_id; });
    ASSERT_NE(agent, forecast->agents.end()) << GetParam() << ": node " << node;
    const std::string where = GetParam() + " node " + std::to_string(node) + " rank " +
                              std::to_string(rank) + " k " + std::to_string(k);
    const ForecastMode& mode = agent->modes.at(rank);
    // Fixture README: probabilities 1e-6, positions 1e-4 m, covariances 1e-4 m^2, headings 1e-6
    // rad (the CSV's 6 and 9 decimals are well inside these).
    EXPECT_NEAR(mode.probability, decoded->Double(row, "prob"), 1e-6) << where;
    EXPECT_LE(std::abs(WrapAngle(agent->heading_rad - decoded->Double(row, "heading_city"))), 1e-6)
        << where;
    EXPECT_NEAR(mode.points_m.at(k)[0], decoded->Double(row, "x"), 1e-4) << where;
    EXPECT_NEAR(mode.points_m.at(k)[1], decoded->Double(row, "y"), 1e-4) << where;
    // 10.5: Sigma_city = R(psi) diag(2 b_x^2, 2 b_y^2) R(psi)^T from the reported scales.
    const double c = std::cos(agent->heading_rad), s = std::sin(agent->heading_rad);
    const double vx = 2 * mode.scales_m[k][0] * mode.scales_m[k][0];
    const double vy = 2 * mode.scales_m[k][1] * mode.scales_m[k][1];
    EXPECT_NEAR(c * c * vx + s * s * vy, decoded->Double(row, "cov_xx"), 1e-4) << where;
    EXPECT_NEAR(c * s * (vx - vy), decoded->Double(row, "cov_xy"), 1e-4) << where;
    EXPECT_NEAR(s * s * vx + c * c * vy, decoded->Double(row, "cov_yy"), 1e-4) << where;
  }
}

TEST_P(DecodeFixtureTest, ForecastsEveryPredictedNodeWithSixModesOverSixtySteps) {
  absl::StatusOr<SceneForecast> forecast = DecodeScene(scene_->encoded.meta, y_hat_, pi_);
  ASSERT_TRUE(forecast.ok()) << forecast.status();
  EXPECT_EQ(forecast->agents.size(), scene_->meta["num_predicted"].get<size_t>());
  for (const AgentForecast& agent : forecast->agents) {
    ASSERT_EQ(agent.modes.size(), 6u) << agent.track_id;
    double sum = 0.0;
    for (const ForecastMode& mode : agent.modes) {
      EXPECT_EQ(mode.points_m.size(), 60u) << agent.track_id;
      sum += mode.probability;
    }
    EXPECT_NEAR(sum, 1.0, 1e-12) << agent.track_id;
  }
}

INSTANTIATE_TEST_SUITE_P(EveryPredictionSet, DecodeFixtureTest,
                         ::testing::Values("cv_fan", "cv_fan_noisy", "misranked"));

// ---- Small outputs: one rule each. ----

// Two nodes at city (100, 200) heading +y and (0, 0) heading +x; node 1 is context only.
SceneMeta TwoNodeMeta() {
  SceneMeta meta;
  meta.scene_id = "s";
  SceneNode a;
  a.track_id = "a";
  a.predict = true;
  a.selected = true;
  a.role = AgentRole::kFocal;
  a.heading_city_rad = M_PI / 2;
  a.x_city_m = 100;
  a.y_city_m = 200;
  SceneNode b;
  b.track_id = "b";
  b.predict = false;
  b.selected = false;
  meta.nodes = {a, b};
  meta.dropped_track_ids = {"gone"};
  return meta;
}

// Mode f of every node moves (f + 1) m per step along its own x axis; scale 0.5, 0.25.
at::Tensor Locations(int64_t nodes, int64_t modes = 6, int64_t steps = 60) {
  at::Tensor y_hat = at::zeros({modes, nodes, steps, 4});
  for (int64_t f = 0; f < modes; ++f) {
    for (int64_t k = 0; k < steps; ++k) {
      y_hat[f].select(1, k).select(1, 0).fill_(static_cast<double>((f + 1) * (k + 1)));
    }
  }
  y_hat.select(3, 2).fill_(0.5);
  y_hat.select(3, 3).fill_(0.25);
  return y_hat;
}

TEST(DecodeSceneTest, RotatesAgentFrameLocationsIntoTheCityFrame) {
  at::Tensor pi = at::zeros({2, 6});
  pi[0][0] = 5.0;
  absl::StatusOr<SceneForecast> forecast = DecodeScene(TwoNodeMeta(), Locations(2), pi);
  ASSERT_TRUE(forecast.ok()) << forecast.status();
  ASSERT_EQ(forecast->agents.size(), 1u);
  const ForecastMode& best = forecast->agents[0].modes[0];
  // Heading +y: one metre ahead of (100, 200) is (100, 201).
  EXPECT_NEAR(best.points_m[0][0], 100.0, 1e-12);
  EXPECT_NEAR(best.points_m[0][1], 201.0, 1e-12);
  EXPECT_DOUBLE_EQ(best.scales_m[0][0], 0.5);
  EXPECT_DOUBLE_EQ(forecast->agents[0].heading_rad, M_PI / 2);
}

TEST(DecodeSceneTest, RanksEqualProbabilitiesWithTheLowerModeFirst) {
  at::Tensor pi = at::zeros({2, 6});
  pi[0][4] = 1.0;
  pi[0][2] = 1.0;
  absl::StatusOr<SceneForecast> forecast = DecodeScene(TwoNodeMeta(), Locations(2), pi);
  ASSERT_TRUE(forecast.ok());
  const std::vector<ForecastMode>& modes = forecast->agents[0].modes;
  // The mode index shows in the step length: mode f moves f + 1 metres per step.
  std::vector<int> order;
  for (const ForecastMode& mode : modes) {
    order.push_back(static_cast<int>(std::lround(mode.points_m[0][1] - 200.0)) - 1);
  }
  EXPECT_THAT(order, ::testing::ElementsAre(2, 4, 0, 1, 3, 5));
}

TEST(DecodeSceneTest, RenormalisesTheProbabilitiesOfTheTopKModes) {
  SceneMeta meta = TwoNodeMeta();
  meta.num_modes = 2;
  at::Tensor pi = at::zeros({2, 6});
  pi[0][0] = std::log(3.0);  // softmax 3/8, then five times 1/8
  absl::StatusOr<SceneForecast> forecast = DecodeScene(meta, Locations(2), pi);
  ASSERT_TRUE(forecast.ok());
  ASSERT_EQ(forecast->agents[0].modes.size(), 2u);
  // float32 logits: log(3) carries ~1e-7 relative rounding.
  EXPECT_NEAR(forecast->agents[0].modes[0].probability, 0.75, 1e-6);
  EXPECT_NEAR(forecast->agents[0].modes[1].probability, 0.25, 1e-6);
}

TEST(DecodeSceneTest, ReturnsTheFirstStepsForAShorterHorizon) {
  SceneMeta meta = TwoNodeMeta();
  meta.horizon_steps = 30;
  absl::StatusOr<SceneForecast> forecast = DecodeScene(meta, Locations(2), at::zeros({2, 6}));
  ASSERT_TRUE(forecast.ok());
  EXPECT_EQ(forecast->agents[0].modes[0].points_m.size(), 30u);
  EXPECT_NEAR(forecast->agents[0].modes[0].points_m[29][1], 230.0, 1e-12);
}

TEST(DecodeSceneTest, ListsContextAndDroppedAgentsAsNotForecast) {
  absl::StatusOr<SceneForecast> forecast =
      DecodeScene(TwoNodeMeta(), Locations(2), at::zeros({2, 6}));
  ASSERT_TRUE(forecast.ok());
  EXPECT_THAT(forecast->not_forecast_track_ids, ::testing::ElementsAre("b", "gone"));
}

// Preprocessing marks the nodes a selection asks for (scene::IsSelected); decoding answers those.
TEST(DecodeSceneTest, ForecastsOnlyTheSelectedNodes) {
  SceneMeta meta = TwoNodeMeta();
  meta.nodes[1].predict = true;  // forecastable, but not asked for (e.g. predict_agents: focal)
  absl::StatusOr<SceneForecast> forecast = DecodeScene(meta, Locations(2), at::zeros({2, 6}));
  ASSERT_TRUE(forecast.ok());
  ASSERT_EQ(forecast->agents.size(), 1u);
  EXPECT_EQ(forecast->agents[0].track_id, "a");
}

TEST(DecodeSceneTest, AnswersAgentsInRequestOrderWhateverTheReferenceNode) {
  SceneMeta meta = TwoNodeMeta();
  meta.nodes[0].input_index = 2;  // the reference (node 0) came last in the request
  meta.nodes[1].input_index = 0;
  meta.nodes[1].predict = true;
  meta.nodes[1].selected = true;
  absl::StatusOr<SceneForecast> forecast = DecodeScene(meta, Locations(2), at::zeros({2, 6}));
  ASSERT_TRUE(forecast.ok()) << forecast.status();
  ASSERT_EQ(forecast->agents.size(), 2u);
  EXPECT_EQ(forecast->agents[0].track_id, "b");
  EXPECT_EQ(forecast->agents[1].track_id, "a");
  // Each keeps its own node's output: a is at (100, 200) heading +y.
  EXPECT_NEAR(forecast->agents[1].modes[0].points_m[0][1], 201.0, 1e-12);
}

TEST(DecodeSceneTest, ReportsOutputOfTheWrongShapeAsInternal) {
  absl::StatusOr<SceneForecast> forecast =
      DecodeScene(TwoNodeMeta(), Locations(3), at::zeros({3, 6}));
  EXPECT_EQ(forecast.status().code(), absl::StatusCode::kInternal);
}

// HivtModel::ForwardScenes answers each scene with its rows of its group's output, a view.
TEST(DecodeSceneTest, DecodesAViewOfTheRowsOfALargerOutput) {
  SceneMeta meta = TwoNodeMeta();
  meta.nodes[0].x_city_m = -50;
  at::Tensor pi = at::zeros({4, 6});
  pi[2][3] = 4.0;  // the view's first node prefers mode 3
  absl::StatusOr<SceneForecast> forecast =
      DecodeScene(meta, Locations(4).narrow(1, 2, 2), pi.narrow(0, 2, 2));
  ASSERT_TRUE(forecast.ok()) << forecast.status();
  const ForecastMode& best = forecast->agents[0].modes[0];
  EXPECT_NEAR(best.points_m[0][0], -50.0, 1e-12);
  EXPECT_NEAR(best.points_m[0][1], 204.0, 1e-12);
}

}  // namespace
}  // namespace hivt::scene
