// Tests for scene/rules: validation and preprocessing decide through the same rules, so a scene
// that passes ValidateScene is one that PreprocessScene accepts, around the same reference agent,
// answering the same agents, and one whose history validation refuses, preprocessing refuses too.
#include "scene/rules.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/error_reason.h"
#include "scene/preprocess.h"
#include "scene/validation.h"

namespace hivt::scene {
namespace {

AgentInput Track(const std::string& track_id, AgentRole role, int steps, double y_m) {
  AgentInput agent;
  agent.track_id = track_id;
  agent.object_type = ObjectType::kVehicle;
  agent.role = role;
  for (int t = 0; t < steps; ++t) {
    AgentState state;
    state.valid = true;
    state.x_m = 100.0 + t;
    state.y_m = y_m;
    agent.history.push_back(state);
  }
  return agent;
}

TEST(SceneRulesTest, AnEgoNotObservedNowIsNotTheReferenceForValidationNorPreprocessing) {
  SceneInput scene;
  scene.scene_id = "dropout";
  scene.agents.push_back(Track("A", AgentRole::kOther, 50, 0.0));
  scene.agents.push_back(Track("AV", AgentRole::kAv, 50, 5.0));
  scene.agents[1].history[kNowStep].valid = false;  // sensor dropout of the ego now
  ASSERT_TRUE(ValidateScene(scene, "scenes[0]", ValidationLimits()).ok());
  absl::StatusOr<EncodedScene> encoded = PreprocessScene(scene, nullptr, {});
  ASSERT_TRUE(encoded.ok()) << encoded.status();
  EXPECT_EQ(encoded->meta.nodes[0].track_id, "A");
  EXPECT_EQ(encoded->av_index, -1);
}

// Random roles, track ids, types, history lengths and validity (seeded, so deterministic).
SceneInput RandomScene(std::mt19937& rng) {
  auto uniform = [&rng](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  SceneInput scene;
  scene.scene_id = "random";
  scene.predict = static_cast<AgentSelection>(uniform(0, 2));
  const int num_agents = uniform(1, 5);
  for (int a = 0; a < num_agents; ++a) {
    AgentInput agent;
    agent.track_id = uniform(0, 4) == 0 ? "AV" : absl::StrCat("t", a);
    agent.role = static_cast<AgentRole>(uniform(0, 3));
    agent.object_type = static_cast<ObjectType>(uniform(0, kNumObjectTypes - 1));
    const int steps = uniform(0, kHistorySteps);
    for (int t = 0; t < steps; ++t) {
      AgentState state;
      state.valid = uniform(0, 9) < 6;
      state.x_m = 1000.0 + 0.5 * t + a;
      state.y_m = 2000.0 - 3.0 * a;
      agent.history.push_back(state);
    }
    if (!agent.history.empty()) agent.history.back().valid = uniform(0, 1) == 1;
    scene.agents.push_back(std::move(agent));
  }
  return scene;
}

TEST(SceneRulesTest, EverySceneThatPassesValidationPreprocessesAroundTheSameReference) {
  std::mt19937 rng(20261220);
  int validated = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const SceneInput scene = RandomScene(rng);
    if (!ValidateScene(scene, "scenes[0]", ValidationLimits()).ok()) continue;
    ++validated;
    absl::StatusOr<EncodedScene> encoded = PreprocessScene(scene, nullptr, {});
    ASSERT_TRUE(encoded.ok()) << "trial " << trial << ": " << encoded.status();
    EXPECT_EQ(encoded->meta.nodes[0].input_index, ReferenceAgentIndex(scene)) << "trial " << trial;
    const std::vector<int> selected = SelectedAgents(scene);
    for (const SceneNode& node : encoded->meta.nodes) {
      EXPECT_EQ(node.predict, IsForecastable(scene.agents[node.input_index])) << "trial " << trial;
      // The agents the decoder answers are the ones constant velocity and admission count.
      EXPECT_EQ(node.selected, std::count(selected.begin(), selected.end(), node.input_index) == 1)
          << "trial " << trial;
    }
  }
  EXPECT_GT(validated, 500) << "too few valid scenes to say much";
}

TEST(SceneRulesTest, ValidationAndPreprocessingRefuseAHistoryWithTheSameFieldAndReason) {
  SceneInput scene;
  scene.scene_id = "bad";
  scene.agents.push_back(Track("A", AgentRole::kFocal, kHistorySteps, 0.0));
  scene.agents.push_back(Track("B", AgentRole::kOther, kHistorySteps, 5.0));
  const auto expect_both = [&](const std::string& field, const std::string& what) {
    const absl::Status validated = ValidateScene(scene, "scenes[0]", ValidationLimits());
    const absl::Status preprocessed = PreprocessScene(scene, nullptr, {}).status();
    for (const absl::Status& status : {validated, preprocessed}) {
      EXPECT_EQ(ReasonOf(status), ErrorReason::kInvalidHistory) << status;
      EXPECT_THAT(std::string(status.message()), ::testing::HasSubstr(field + ": " + what));
    }
    EXPECT_THAT(std::string(validated.message()), ::testing::HasSubstr("scenes[0]." + field));
  };
  scene.agents[1].history[3].velocity_x_mps = std::nan("");
  expect_both("agents[1].states[3].velocity_x_mps", "not finite");
  scene.agents[1].history[3].velocity_x_mps.reset();
  scene.agents[1].history[7].y_m = 2e6;
  expect_both("agents[1].states[7].y", "2e+06 m is beyond");
  scene.agents[1].history[7].y_m = 5.0;
  scene.agents[1].history.insert(scene.agents[1].history.begin(), scene.agents[1].history[0]);
  expect_both("agents[1].states", "51 states, at most 50");
}

}  // namespace
}  // namespace hivt::scene
