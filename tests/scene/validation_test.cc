#include "scene/validation.h"

#include <cmath>
#include <limits>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>

#include "support/scene_builders.h"

namespace hivt::scene {
namespace {

using hivt::testing::StraightAgent;
using hivt::testing::ValidScene;

// Expects INVALID_ARGUMENT whose message names `field` and contains `what`.
void ExpectInvalid(const absl::Status& status, const std::string& field, const std::string& what) {
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_NE(status.message().find(field + ": "), std::string::npos)
      << "field " << field << " not named in: " << status;
  EXPECT_NE(status.message().find(what), std::string::npos) << status;
}

TEST(ValidationTest, AcceptsAValidScene) {
  EXPECT_TRUE(ValidateScenes({ValidScene()}, ValidationLimits()).ok());
}

TEST(ValidationTest, RejectsARequestWithoutScenes) {
  ExpectInvalid(ValidateScenes({}, ValidationLimits()), "scenes", "no scenes");
}

TEST(ValidationTest, RejectsMoreScenesThanTheLimit) {
  ValidationLimits limits;
  limits.max_scenes_per_request = 2;
  ExpectInvalid(ValidateScenes({ValidScene(), ValidScene(), ValidScene()}, limits), "scenes",
                "limits.max_scenes_per_request");
}

TEST(ValidationTest, RejectsASceneWithoutAgents) {
  SceneInput scene = ValidScene();
  scene.agents.clear();
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents", "no agents");
}

TEST(ValidationTest, RejectsMoreAgentsThanTheLimit) {
  ValidationLimits limits;
  limits.max_agents_per_scene = 1;
  ExpectInvalid(ValidateScenes({ValidScene()}, limits), "scenes[0].agents",
                "limits.max_agents_per_scene");
}

TEST(ValidationTest, RejectsANonFinitePosition) {
  SceneInput scene = ValidScene();
  scene.agents[1].history[kNowStep].x_m = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()),
                absl::StrCat("scenes[0].agents[1].states[", kNowStep, "].x"), "not finite");
}

TEST(ValidationTest, RejectsAnInfiniteHeading) {
  SceneInput scene = ValidScene();
  scene.agents[0].history[3].heading_rad = std::numeric_limits<double>::infinity();
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()),
                "scenes[0].agents[0].states[3].heading_rad", "not finite");
}

TEST(ValidationTest, RejectsAFinitePositionBeyondTheCityFrameBoundNamingFieldAndBound) {
  SceneInput scene = ValidScene();
  scene.agents[1].history[kNowStep].x_m = 1e39;  // finite, but inf once cast to float32
  const absl::Status status = ValidateScenes({scene}, ValidationLimits());
  ExpectInvalid(status, absl::StrCat("scenes[0].agents[1].states[", kNowStep, "].x"),
                "1e+39 m is beyond");
  EXPECT_NE(status.message().find("|x| <= 1e+06 m"), std::string::npos) << status;
  scene.agents[1].history[kNowStep].x_m = 0.0;
  scene.agents[1].history[3].y_m = -1e6 - 1.0;
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents[1].states[3].y",
                "|y| <= 1e+06 m");
  scene.agents[1].history[3].y_m = -1e6;  // the bound itself is inside
  EXPECT_TRUE(ValidateScenes({scene}, ValidationLimits()).ok());
}

TEST(ValidationTest, AcceptsSubnormalCoordinates) {
  SceneInput scene = ValidScene();
  scene.agents[1].history[kNowStep].x_m = 5e-324;
  EXPECT_TRUE(ValidateScenes({scene}, ValidationLimits()).ok());
}

TEST(ValidationTest, IgnoresValuesOfInvalidStates) {
  SceneInput scene = ValidScene();
  scene.agents[1].history[10].valid = false;
  scene.agents[1].history[10].y_m = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(ValidateScenes({scene}, ValidationLimits()).ok());
}

TEST(ValidationTest, RejectsMoreThanFiftyHistoryStates) {
  SceneInput scene = ValidScene();
  scene.agents[1] = StraightAgent("other", 0, 0, 1, 0, /*steps=*/51);
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents[1].states",
                "at most 50");
}

TEST(ValidationTest, RejectsDuplicateTrackIds) {
  SceneInput scene = ValidScene();
  scene.agents[1].track_id = "focal";
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents[1].track_id",
                "duplicate track id");
}

TEST(ValidationTest, RejectsAnEmptyTrackId) {
  SceneInput scene = ValidScene();
  scene.agents[1].track_id.clear();
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents[1].track_id",
                "empty");
}

TEST(ValidationTest, RejectsAnAgentWithNoValidState) {
  SceneInput scene = ValidScene();
  for (AgentState& state : scene.agents[1].history) state.valid = false;
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents[1].states",
                "no valid state");
}

TEST(ValidationTest, RejectsAHorizonOutOfRange) {
  SceneInput scene = ValidScene();
  scene.horizon_steps = 61;
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].horizon_steps",
                "outside 1-60");
}

TEST(ValidationTest, RejectsModesOutOfRange) {
  SceneInput scene = ValidScene();
  scene.num_modes = 7;
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].num_modes", "outside 1-6");
}

TEST(ValidationTest, RejectsAFocalAgentNotValidNow) {
  SceneInput scene = ValidScene();
  scene.agents[0].history.back().valid = false;
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents",
                "focal agent is not valid now");
}

TEST(ValidationTest, RejectsTwoFocalAgents) {
  SceneInput scene = ValidScene();
  scene.agents[1].role = AgentRole::kFocal;
  ExpectInvalid(ValidateScenes({scene}, ValidationLimits()), "scenes[0].agents[1].role",
                "second focal agent");
}

TEST(ValidationTest, NamesTheSceneIndexOfTheFirstBadScene) {
  SceneInput bad = ValidScene();
  bad.num_modes = 0;
  ExpectInvalid(ValidateScenes({ValidScene(), bad}, ValidationLimits()), "scenes[1].num_modes",
                "outside");
}

TEST(ValidationTest, ReferenceAgentFallsBackToTheEgoThenTheFirstAgentValidNow) {
  SceneInput scene = ValidScene();
  scene.agents[0].role = AgentRole::kOther;
  scene.agents[1].role = AgentRole::kAv;
  EXPECT_EQ(ReferenceAgentIndex(scene), 1);
  scene.agents[1].role = AgentRole::kOther;
  scene.agents[0].history.back().valid = false;
  EXPECT_EQ(ReferenceAgentIndex(scene), 1);
}

TEST(ValidationTest, ReferenceAgentSkipsAnEgoNotValidNowAndKnowsTheEgoByTrackId) {
  SceneInput scene = ValidScene();
  scene.agents[0].role = AgentRole::kOther;
  scene.agents.push_back(StraightAgent("AV", 0, 0, 1, 0));
  EXPECT_EQ(ReferenceAgentIndex(scene), 2) << "track AV is the ego without role kAv";
  scene.agents[2].history.back().valid = false;
  EXPECT_EQ(ReferenceAgentIndex(scene), 0) << "an ego not valid now is passed over";
}

TEST(ValidationTest, ForecastsOnlyMovingTypesWithTwoStatesValidNow) {
  EXPECT_TRUE(IsForecastable(StraightAgent("a", 0, 0, 1, 0, 2)));
  EXPECT_FALSE(IsForecastable(StraightAgent("a", 0, 0, 1, 0, 1))) << "one state";
  EXPECT_FALSE(IsForecastable(StraightAgent("a", 0, 0, 1, 0, 50, ObjectType::kStatic)));
  AgentInput stale = StraightAgent("a", 0, 0, 1, 0, 50);
  stale.history.back().valid = false;
  EXPECT_FALSE(IsForecastable(stale)) << "not valid now";
}

TEST(ValidationTest, SelectedAgentsHonoursTheSelection) {
  SceneInput scene = ValidScene();
  EXPECT_EQ(SelectedAgents(scene), (std::vector<int>{0, 1}));
  scene.predict = AgentSelection::kFocal;
  EXPECT_EQ(SelectedAgents(scene), (std::vector<int>{0}));
  scene.agents[1].role = AgentRole::kScored;
  scene.predict = AgentSelection::kScored;
  EXPECT_EQ(SelectedAgents(scene), (std::vector<int>{0, 1}));
}

}  // namespace
}  // namespace hivt::scene
