// Tests for scene/preprocess: parity with every fixtures/preprocess scene (features.pt and the CSV
// tables), and the rules of preprocessing.md 2-7 on small synthetic scenes.
#include "scene/preprocess.h"

#include <cmath>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <absl/strings/str_replace.h>
#include <absl/strings/str_split.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/error_reason.h"
#include "model/tensor_dict.h"
#include "scene/features_fixtures.h"
#include "scene/frame.h"
#include "support/fixture_paths.h"

namespace hivt::scene {
namespace {

using ::hivt::testing::FixturePath;
using testing::CsvTable;
using testing::FixtureScene;

// Fixture README tolerances: positions and vectors 1e-4 m absolute against features.pt (float32
// values up to ~300 m carry ~3e-5 m of rounding); angles 1e-6 rad compared through wrap().
constexpr double kPositionTolM = 1e-4;
constexpr double kAngleTolRad = 1e-6;

// Max |a - b| over two float tensors of the same shape, with a message naming the worst entry.
void ExpectAllClose(const at::Tensor& actual, const at::Tensor& expected, double tolerance,
                    const std::string& what) {
  ASSERT_EQ(actual.sizes(), expected.sizes()) << what;
  if (actual.numel() == 0) return;
  const at::Tensor diff = (actual.to(at::kDouble) - expected.to(at::kDouble)).abs().flatten();
  const int64_t worst = diff.argmax().item<int64_t>();
  EXPECT_LE(diff[worst].item<double>(), tolerance)
      << what << ": worst flat index " << worst << " actual "
      << actual.flatten()[worst].item<double>() << " expected "
      << expected.flatten()[worst].item<double>();
}

void ExpectEqualTensors(const at::Tensor& actual, const at::Tensor& expected,
                        const std::string& what) {
  ASSERT_EQ(actual.sizes(), expected.sizes()) << what;
  ASSERT_EQ(actual.scalar_type(), expected.scalar_type()) << what;
  if (actual.numel() == 0) return;
  const at::Tensor differs = (actual != expected).flatten().nonzero();
  EXPECT_EQ(differs.size(0), 0) << what << ": " << differs.size(0) << " entries differ, first at "
                                << differs[0].item<int64_t>();
}

double AngleDiff(double a, double b) { return std::abs(WrapAngle(a - b)); }

// Each fixture scene is read and preprocessed once per test binary run, then shared by the tests
// of that scene.
class PreprocessFixtureTest : public ::testing::TestWithParam<std::string> {
 protected:
  static void TearDownTestSuite() {
    Scenes().clear();
    Features().clear();
  }

  void SetUp() override {
    const std::filesystem::path dir = FixturePath("fixtures/preprocess/" + GetParam());
    if (!std::filesystem::exists(dir)) GTEST_SKIP() << "shared fixture missing: " << dir;
    std::unique_ptr<FixtureScene>& entry = Scenes()[GetParam()];
    if (entry == nullptr) {
      absl::StatusOr<std::unique_ptr<FixtureScene>> loaded = testing::LoadFixtureScene(GetParam());
      ASSERT_TRUE(loaded.ok()) << loaded.status();
      entry = *std::move(loaded);
      absl::StatusOr<model::TensorDict> features = model::LoadTensorDict(dir / "features.pt");
      ASSERT_TRUE(features.ok()) << features.status();
      Features()[GetParam()] = *std::move(features);
    }
    fixture_ = entry.get();
  }

  const EncodedScene& encoded() const { return fixture_->encoded; }
  const at::Tensor& Expected(const std::string& name) const {
    const at::Tensor* tensor = model::FindTensor(Features().at(GetParam()), name);
    EXPECT_NE(tensor, nullptr) << GetParam() << ": features.pt has no " << name;
    return *tensor;
  }
  CsvTable Table(const std::string& file) const {
    absl::StatusOr<CsvTable> table = testing::ReadCsv(fixture_->dir / file);
    EXPECT_TRUE(table.ok()) << table.status();
    return table.ok() ? *std::move(table) : CsvTable{};
  }
  std::string What(const std::string& item) const { return GetParam() + ": " + item; }

 public:
  // The checks of one scene, each stating the behaviour it checks (run by the test below).
  void KeepsTheFixtureNodesInTheFixtureOrder();
  void PlacesTheSceneFrameOnTheReferenceAgent();
  void MatchesTheHistoryTensors();
  void MatchesTheFutureTargets();
  void MatchesRotateAnglesHeadingsAndTheirSources();
  void MatchesClassesCategoriesAndPredictMask();
  void BuildsTheFullOrderedAgentGraph();
  void SelectsTheFixtureLaneSegmentsInOrder();
  void MatchesTheLaneTensors();
  void MatchesTheLaneActorPairsExactly();
  void MatchesTheLaneActorVectors();
  void GivesThePerStepAgentAgentCountsOfTheFixture();

 protected:
  const FixtureScene* fixture_ = nullptr;
  // Loaded once per fixture scene for the whole suite.
  static std::map<std::string, std::unique_ptr<FixtureScene>>& Scenes() {
    static std::map<std::string, std::unique_ptr<FixtureScene>> scenes;
    return scenes;
  }
  static std::map<std::string, model::TensorDict>& Features() {
    static std::map<std::string, model::TensorDict> features;
    return features;
  }
};

void PreprocessFixtureTest::KeepsTheFixtureNodesInTheFixtureOrder() {
  const CsvTable agents = Table("agents.csv");
  ASSERT_EQ(encoded().meta.nodes.size(), agents.rows.size()) << What("node count");
  for (size_t i = 0; i < agents.rows.size(); ++i) {
    EXPECT_EQ(encoded().meta.nodes[i].track_id, agents.Text(i, "track_id")) << What("node order");
  }
  EXPECT_EQ(encoded().num_nodes, Expected("num_nodes").item<int64_t>()) << What("num_nodes");
  EXPECT_EQ(encoded().agent_index, Expected("agent_index").item<int64_t>()) << What("agent_index");
  EXPECT_EQ(encoded().av_index, Expected("av_index").item<int64_t>()) << What("av_index");
}

void PreprocessFixtureTest::PlacesTheSceneFrameOnTheReferenceAgent() {
  // Both sides compute origin and theta in float64 from the same decimal inputs: 1e-9 is rounding.
  const at::Tensor origin = Expected("origin").to(at::kDouble).reshape({2});
  EXPECT_NEAR(encoded().meta.origin_x_city_m, origin[0].item<double>(), 1e-9) << What("origin");
  EXPECT_NEAR(encoded().meta.origin_y_city_m, origin[1].item<double>(), 1e-9) << What("origin");
  EXPECT_NEAR(encoded().meta.theta_rad, Expected("theta").item<double>(), 1e-9) << What("theta");
}

void PreprocessFixtureTest::MatchesTheHistoryTensors() {
  ExpectAllClose(encoded().input.positions, Expected("positions"), kPositionTolM,
                 What("positions"));
  ExpectAllClose(encoded().input.x, Expected("x"), kPositionTolM, What("x"));
  ExpectEqualTensors(encoded().input.bos_mask, Expected("bos_mask"), What("bos_mask"));
  ExpectEqualTensors(encoded().input.padding_mask, Expected("padding_mask"), What("padding_mask"));
}

void PreprocessFixtureTest::MatchesTheFutureTargets() {
  ExpectAllClose(encoded().input.y, Expected("y"), kPositionTolM, What("y"));
}

void PreprocessFixtureTest::MatchesRotateAnglesHeadingsAndTheirSources() {
  const at::Tensor expected = Expected("rotate_angles");
  ASSERT_EQ(encoded().input.rotate_angles.sizes(), expected.sizes()) << What("rotate_angles");
  const CsvTable agents = Table("agents.csv");
  for (int64_t i = 0; i < encoded().num_nodes; ++i) {
    const SceneNode& node = encoded().meta.nodes[i];
    const std::string where = What(absl::StrCat("node ", i));
    EXPECT_LE(
        AngleDiff(encoded().input.rotate_angles[i].item<double>(), expected[i].item<double>()),
        kAngleTolRad)
        << where;
    // The CSV's 9 decimals add 5e-10 rad.
    EXPECT_LE(AngleDiff(node.heading_city_rad, agents.Double(i, "heading_city")), kAngleTolRad)
        << where;
    EXPECT_EQ(static_cast<int>(node.heading_source), agents.Int(i, "heading_source")) << where;
  }
}

void PreprocessFixtureTest::MatchesClassesCategoriesAndPredictMask() {
  ExpectEqualTensors(encoded().input.agent_type, Expected("agent_type"), What("agent_type"));
  ExpectEqualTensors(encoded().agent_category, Expected("agent_category"), What("agent_category"));
  ExpectEqualTensors(encoded().predict_mask, Expected("predict_mask"), What("predict_mask"));
}

void PreprocessFixtureTest::BuildsTheFullOrderedAgentGraph() {
  ExpectEqualTensors(encoded().input.edge_index, Expected("edge_index"), What("edge_index"));
}

void PreprocessFixtureTest::SelectsTheFixtureLaneSegmentsInOrder() {
  const CsvTable lanes = Table("lanes.csv");
  ASSERT_EQ(encoded().lane_segments.size(), lanes.rows.size()) << What("lane count");
  ASSERT_NE(fixture_->map == nullptr, !lanes.rows.empty()) << What("map presence");
  const std::vector<map::LaneSegment>& kept = encoded().lane_segments;
  for (size_t l = 0; l < lanes.rows.size(); ++l) {
    const map::LaneSegment& segment = kept[l];
    EXPECT_EQ(segment.polyline_id, lanes.Int(l, "polyline_id")) << What(absl::StrCat("lane ", l));
    EXPECT_EQ(segment.segment_index, lanes.Int(l, "segment")) << What(absl::StrCat("lane ", l));
  }
  EXPECT_EQ(static_cast<int64_t>(lanes.rows.size()),
            fixture_->meta["num_lane_segments"].get<int64_t>());
}

void PreprocessFixtureTest::MatchesTheLaneTensors() {
  ExpectAllClose(encoded().lane_positions, Expected("lane_positions"), kPositionTolM,
                 What("lane_positions"));
  ExpectAllClose(encoded().input.lane_vectors, Expected("lane_vectors"), kPositionTolM,
                 What("lane_vectors"));
  ExpectEqualTensors(encoded().input.is_intersections, Expected("is_intersections"),
                     What("is_intersections"));
  ExpectEqualTensors(encoded().input.turn_directions, Expected("turn_directions"),
                     What("turn_directions"));
  ExpectEqualTensors(encoded().input.traffic_controls, Expected("traffic_controls"),
                     What("traffic_controls"));
}

void PreprocessFixtureTest::MatchesTheLaneActorPairsExactly() {
  // README: lane_actor_index = nonzero(lane_actor_mask), lane-major. Both sides decide in float64,
  // so even the near-threshold pairs listed in meta.json must agree.
  const at::Tensor expected_index = Expected("lane_actor_mask").nonzero().t().contiguous();
  ExpectEqualTensors(encoded().input.lane_actor_index, expected_index, What("lane_actor_index"));
  EXPECT_EQ(encoded().input.lane_actor_index.size(1),
            fixture_->meta["num_lane_actor_edges"].get<int64_t>());
}

void PreprocessFixtureTest::MatchesTheLaneActorVectors() {
  const at::Tensor expected_index = Expected("lane_actor_mask").nonzero().t();
  ASSERT_EQ(encoded().input.lane_actor_index.sizes(), expected_index.sizes());
  // The reference vectors from the float32 fixture tensors, as the README defines them.
  const at::Tensor now = Expected("positions").select(1, kNowStep);
  const at::Tensor expected = Expected("lane_positions").index_select(0, expected_index[0]) -
                              now.index_select(0, expected_index[1]);
  ExpectAllClose(encoded().input.lane_actor_vectors, expected, kPositionTolM,
                 What("lane_actor_vectors"));
}

// Spec 6.2 is model-side; the counts that follow from our positions must equal aa_steps.csv. Pairs
// within 1e-3 m of local_radius (meta.json) are decided by their listed float64 distance, since
// float32 positions may round them either way.
void PreprocessFixtureTest::GivesThePerStepAgentAgentCountsOfTheFixture() {
  const double local_radius_m = fixture_->meta["config"]["local_radius"].get<double>();
  std::map<std::tuple<int64_t, int64_t, int64_t>, double> near;
  for (const auto& entry : fixture_->meta["near_threshold_agent_agent"]) {
    near[{entry[0].get<int64_t>(), entry[1].get<int64_t>(), entry[2].get<int64_t>()}] =
        entry[3].get<double>();
  }
  const CsvTable steps = Table("aa_steps.csv");
  ASSERT_EQ(steps.rows.size(), static_cast<size_t>(kHistorySteps));
  const int64_t n = encoded().num_nodes;
  const at::Tensor positions_tensor = encoded().input.positions.to(at::kDouble).contiguous();
  const at::Tensor valid_tensor =
      encoded().input.padding_mask.slice(1, 0, kHistorySteps).logical_not().contiguous();
  const auto positions = positions_tensor.accessor<double, 3>();
  const auto valid = valid_tensor.accessor<bool, 2>();
  for (int64_t t = 0; t < kHistorySteps; ++t) {
    int64_t valid_agents = 0, valid_pairs = 0, edges = 0;
    std::vector<int64_t> in_degree(n, 0);
    for (int64_t j = 0; j < n; ++j) {
      valid_agents += valid[j][t] ? 1 : 0;
      for (int64_t i = 0; i < n; ++i) {
        if (i == j || !valid[j][t] || !valid[i][t]) continue;
        ++valid_pairs;
        const auto listed = near.find({t, j, i});
        const double dx = positions[j][t][0] - positions[i][t][0];
        const double dy = positions[j][t][1] - positions[i][t][1];
        const double distance = listed != near.end() ? listed->second : std::hypot(dx, dy);
        if (distance < local_radius_m) {
          ++edges;
          ++in_degree[i];
        }
      }
    }
    const std::string where = What(absl::StrCat("t=", t));
    EXPECT_EQ(valid_agents, steps.Int(t, "valid_agents")) << where;
    EXPECT_EQ(valid_pairs, steps.Int(t, "valid_pairs")) << where;
    EXPECT_EQ(edges, steps.Int(t, "edges")) << where;
    EXPECT_EQ(absl::StrJoin(in_degree, " "), steps.Text(t, "in_degree")) << where;
  }
}

std::string TestName(const ::testing::TestParamInfo<std::string>& info) {
  return absl::StrReplaceAll(info.param, {{"-", "_"}});
}

// One test per fixture scene runs its checks: ctest runs every test in a process of its own, and
// each process reads and preprocesses its scene (seconds under the sanitizers), so one scene's
// checks share that work. A failure names its check.
TEST_P(PreprocessFixtureTest, MatchesTheFixtureInEveryTensorAndTable) {
  using Check = void (PreprocessFixtureTest::*)();
  const std::vector<std::pair<const char*, Check>> checks = {
      {"KeepsTheFixtureNodesInTheFixtureOrder",
       &PreprocessFixtureTest::KeepsTheFixtureNodesInTheFixtureOrder},
      {"PlacesTheSceneFrameOnTheReferenceAgent",
       &PreprocessFixtureTest::PlacesTheSceneFrameOnTheReferenceAgent},
      {"MatchesTheHistoryTensors", &PreprocessFixtureTest::MatchesTheHistoryTensors},
      {"MatchesTheFutureTargets", &PreprocessFixtureTest::MatchesTheFutureTargets},
      {"MatchesRotateAnglesHeadingsAndTheirSources",
       &PreprocessFixtureTest::MatchesRotateAnglesHeadingsAndTheirSources},
      {"MatchesClassesCategoriesAndPredictMask",
       &PreprocessFixtureTest::MatchesClassesCategoriesAndPredictMask},
      {"BuildsTheFullOrderedAgentGraph", &PreprocessFixtureTest::BuildsTheFullOrderedAgentGraph},
      {"SelectsTheFixtureLaneSegmentsInOrder",
       &PreprocessFixtureTest::SelectsTheFixtureLaneSegmentsInOrder},
      {"MatchesTheLaneTensors", &PreprocessFixtureTest::MatchesTheLaneTensors},
      {"MatchesTheLaneActorPairsExactly", &PreprocessFixtureTest::MatchesTheLaneActorPairsExactly},
      {"MatchesTheLaneActorVectors", &PreprocessFixtureTest::MatchesTheLaneActorVectors},
      {"GivesThePerStepAgentAgentCountsOfTheFixture",
       &PreprocessFixtureTest::GivesThePerStepAgentAgentCountsOfTheFixture},
  };
  for (const auto& [name, check] : checks) {
    SCOPED_TRACE(name);
    (this->*check)();
  }
}

INSTANTIATE_TEST_SUITE_P(EveryFixtureScene, PreprocessFixtureTest,
                         ::testing::ValuesIn(testing::PreprocessFixtureNames()), TestName);

// ---- Synthetic scenes: one rule each. ----

AgentInput Agent(const std::string& track_id, ObjectType type,
                 const std::vector<std::pair<double, double>>& positions) {
  AgentInput agent;
  agent.track_id = track_id;
  agent.object_type = type;
  for (const auto& [x, y] : positions) {
    AgentState state;
    state.valid = true;
    state.x_m = x;
    state.y_m = y;
    agent.history.push_back(state);
  }
  return agent;
}

SceneInput TwoAgentScene() {
  SceneInput scene;
  scene.scene_id = "synthetic";
  AgentInput focal = Agent("focal", ObjectType::kVehicle, {{1000, 2000}, {1001, 2000}});
  focal.role = AgentRole::kFocal;
  scene.agents.push_back(Agent("other", ObjectType::kPedestrian, {{1000, 2010}, {1000, 2011}}));
  scene.agents.push_back(focal);
  return scene;
}

EncodedScene Preprocess(const SceneInput& scene, const map::LaneIndex* lanes = nullptr,
                        double map_radius_m = 100.0) {
  PreprocessOptions options;
  options.map_radius_m = map_radius_m;
  absl::StatusOr<EncodedScene> encoded = PreprocessScene(scene, lanes, options);
  EXPECT_TRUE(encoded.ok()) << encoded.status();
  return encoded.ok() ? *std::move(encoded) : EncodedScene{};
}

TEST(PreprocessSceneTest, PutsTheFocalAgentFirstAndRightAlignsShortHistories) {
  const EncodedScene encoded = Preprocess(TwoAgentScene());
  ASSERT_EQ(encoded.num_nodes, 2);
  EXPECT_EQ(encoded.meta.nodes[0].track_id, "focal");
  EXPECT_EQ(encoded.meta.nodes[1].track_id, "other");
  // Two states fill slots 48 and 49; the track starts at 48.
  EXPECT_TRUE(encoded.input.padding_mask[0][47].item<bool>());
  EXPECT_FALSE(encoded.input.padding_mask[0][48].item<bool>());
  EXPECT_TRUE(encoded.input.bos_mask[0][48].item<bool>());
  EXPECT_FALSE(encoded.input.bos_mask[0][kNowStep].item<bool>());
}

TEST(PreprocessSceneTest, RotatesTheSceneFrameToTheReferenceHeading) {
  const EncodedScene encoded = Preprocess(TwoAgentScene());
  // The focal agent drives east (theta 0); the pedestrian walks north, 10-11 m to its left.
  EXPECT_DOUBLE_EQ(encoded.meta.theta_rad, 0.0);
  EXPECT_NEAR(encoded.input.positions[1][kNowStep][0].item<float>(), -1.0, 1e-6);
  EXPECT_NEAR(encoded.input.positions[1][kNowStep][1].item<float>(), 11.0, 1e-6);
  EXPECT_NEAR(encoded.input.rotate_angles[1].item<float>(), M_PI / 2, 1e-6);
  EXPECT_EQ(encoded.input.rotate_angles[0].item<float>(), 0.0f)
      << "the reference node has exactly 0";
}

TEST(PreprocessSceneTest, WalksBackToTheLatestPositionThatDiffersForTheHeading) {
  SceneInput scene = TwoAgentScene();
  // Slots 47, 48, 49: moved north-east, then stood still: the heading comes from 47 -> 49.
  scene.agents[0] = Agent("other", ObjectType::kVehicle, {{0, 0}, {1, 1}, {1, 1}});
  const EncodedScene encoded = Preprocess(scene);
  EXPECT_EQ(encoded.meta.nodes[1].heading_source, HeadingSource::kDisplacement);
  EXPECT_NEAR(encoded.meta.nodes[1].heading_city_rad, M_PI / 4, 1e-12);
}

TEST(PreprocessSceneTest, FallsBackToTheInputHeadingForASingleObservation) {
  SceneInput scene = TwoAgentScene();
  scene.agents[0] = Agent("other", ObjectType::kVehicle, {{5, 5}});
  scene.agents[0].history.back().heading_rad = 2.5;
  const EncodedScene encoded = Preprocess(scene);
  EXPECT_EQ(encoded.meta.nodes[1].heading_source, HeadingSource::kInputHeading);
  EXPECT_NEAR(encoded.meta.nodes[1].heading_city_rad, 2.5, 1e-12);
  EXPECT_FALSE(encoded.predict_mask[1].item<bool>()) << "one valid state is not forecast";
}

TEST(PreprocessSceneTest, FallsBackToZeroWhenNoDirectionIsKnown) {
  SceneInput scene = TwoAgentScene();
  scene.agents[0] = Agent("other", ObjectType::kVehicle, {{5, 5}, {5, 5}, {5, 5}});
  const EncodedScene encoded = Preprocess(scene);
  EXPECT_EQ(encoded.meta.nodes[1].heading_source, HeadingSource::kDefault);
  EXPECT_NEAR(encoded.meta.nodes[1].heading_city_rad, 0.0, 1e-12);
  EXPECT_TRUE(encoded.predict_mask[1].item<bool>()) << "three valid states of a vehicle";
}

TEST(PreprocessSceneTest, DropsAgentsNotObservedNowAndReportsThem) {
  SceneInput scene = TwoAgentScene();
  AgentInput gone = Agent("gone", ObjectType::kVehicle, {{0, 0}, {1, 0}});
  gone.history.back().valid = false;
  scene.agents.push_back(gone);
  const EncodedScene encoded = Preprocess(scene);
  EXPECT_EQ(encoded.num_nodes, 2);
  EXPECT_THAT(encoded.meta.dropped_track_ids, ::testing::ElementsAre("gone"));
}

TEST(PreprocessSceneTest, ReportsTheEgoAsAvIndexOnlyWhenObservedNow) {
  SceneInput scene = TwoAgentScene();
  scene.agents.push_back(Agent("AV", ObjectType::kVehicle, {{1100, 2000}, {1101, 2000}}));
  EXPECT_EQ(Preprocess(scene).av_index, 2);
  scene.agents.back().history.back().valid = false;
  EXPECT_EQ(Preprocess(scene).av_index, -1);
}

TEST(PreprocessSceneTest, KeepsContextClassesButDoesNotForecastThem) {
  SceneInput scene = TwoAgentScene();
  scene.agents[0].object_type = ObjectType::kStatic;
  const EncodedScene encoded = Preprocess(scene);
  EXPECT_EQ(encoded.num_nodes, 2);
  EXPECT_FALSE(encoded.predict_mask[1].item<bool>());
  EXPECT_EQ(encoded.input.agent_type[1].item<int64_t>(), 5);
}

TEST(PreprocessSceneTest, RejectsAReferenceAgentNotObservedNow) {
  SceneInput scene = TwoAgentScene();
  scene.agents[1].history.back().valid = false;
  absl::StatusOr<EncodedScene> encoded = PreprocessScene(scene, nullptr, {});
  EXPECT_EQ(encoded.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(encoded.status().message(), ::testing::HasSubstr("agents[1].states"));
}

TEST(PreprocessSceneTest, RejectsMoreThanFiftyStates) {
  SceneInput scene = TwoAgentScene();
  scene.agents[0].history.resize(kHistorySteps + 1, scene.agents[0].history.back());
  EXPECT_EQ(PreprocessScene(scene, nullptr, {}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(PreprocessSceneTest, RejectsANonFiniteValidPosition) {
  SceneInput scene = TwoAgentScene();
  scene.agents[0].history[0].x_m = std::nan("");
  absl::StatusOr<EncodedScene> encoded = PreprocessScene(scene, nullptr, {});
  EXPECT_EQ(ReasonOf(encoded.status()), ErrorReason::kInvalidHistory);
  EXPECT_THAT(encoded.status().message(), ::testing::HasSubstr("agents[0].states[0]"));
}

TEST(PreprocessSceneTest, KeepsOnlySegmentsStartingStrictlyWithinTheMapRadius) {
  // A lane along the focal agent's x axis with a vertex exactly 100 m ahead (excluded, 7.4).
  map::LanePolyline lane;
  lane.id = 1;
  lane.points_city_m = {{1001 + 50, 2000}, {1001 + 100, 2000}, {1001 + 150, 2000}};
  lane.segment_is_intersection = {1, 0};
  SceneInput scene = TwoAgentScene();
  scene.agents.erase(scene.agents.begin());  // the focal agent alone
  absl::StatusOr<map::LaneIndex> index = map::LaneIndex::Build({lane});
  ASSERT_TRUE(index.ok());
  const EncodedScene encoded = Preprocess(scene, &*index);
  ASSERT_EQ(encoded.lane_segments.size(), 1u);
  EXPECT_EQ(encoded.input.is_intersections[0].item<uint8_t>(), 1);
  EXPECT_NEAR(encoded.input.lane_vectors[0][0].item<float>(), 50.0, 1e-5);
  ASSERT_EQ(encoded.input.lane_actor_index.size(1), 1);
  EXPECT_NEAR(encoded.input.lane_actor_vectors[0][0].item<float>(), 50.0, 1e-5);
  EXPECT_EQ(Preprocess(scene, &*index, 100.001).lane_segments.size(), 2u);
}

// A lane-set whose segments all start at the agents: every segment pairs with every agent.
TEST(PreprocessSceneTest, RejectsMoreLaneSegmentsThanTheLimitBeforeBuildingTheirPairs) {
  std::vector<map::LanePolyline> lanes;
  for (int l = 0; l < 100; ++l) {
    map::LanePolyline lane;
    lane.id = l;
    lane.points_city_m.assign(10, {1001, 2000});  // a single-point lane: 9 segments
    lane.segment_is_intersection.assign(9, 0);
    lanes.push_back(std::move(lane));
  }
  absl::StatusOr<map::LaneIndex> index = map::LaneIndex::Build(lanes);
  ASSERT_TRUE(index.ok()) << index.status();
  PreprocessOptions options;
  options.max_lane_segments = 900;
  options.map_field = "hd_map.av2_map_json";
  ASSERT_TRUE(PreprocessScene(TwoAgentScene(), &*index, options).ok()) << "900 segments fit";
  options.max_lane_segments = 899;
  absl::StatusOr<EncodedScene> encoded = PreprocessScene(TwoAgentScene(), &*index, options);
  EXPECT_EQ(encoded.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReasonOf(encoded.status()), ErrorReason::kInvalidMap);
  EXPECT_THAT(std::string(encoded.status().message()),
              ::testing::StartsWith("invalid_map: hd_map.av2_map_json: lane segments within 100 m "
                                    "of the agents exceed limits.max_lane_segments_per_scene "
                                    "(899)"));
  EXPECT_THAT(encoded.status().message(), ::testing::HasSubstr("900 candidates"));
}

TEST(PreprocessSceneTest, TakesTheFirstAgentObservedNowWhenTheEgoIsNot) {
  SceneInput scene = TwoAgentScene();
  scene.agents[1].role = AgentRole::kOther;
  scene.agents.push_back(Agent("AV", ObjectType::kVehicle, {{1100, 2000}, {1101, 2000}}));
  scene.agents.back().role = AgentRole::kAv;
  EXPECT_EQ(Preprocess(scene).meta.nodes[0].track_id, "AV");
  scene.agents.back().history.back().valid = false;
  const EncodedScene encoded = Preprocess(scene);
  EXPECT_EQ(encoded.meta.nodes[0].track_id, "other");
  EXPECT_THAT(encoded.meta.dropped_track_ids, ::testing::ElementsAre("AV"));
}

TEST(PreprocessSceneTest, GivesEmptyLaneTensorsWithoutAMap) {
  const EncodedScene encoded = Preprocess(TwoAgentScene());
  EXPECT_EQ(encoded.input.lane_vectors.sizes(), (std::vector<int64_t>{0, 2}));
  EXPECT_EQ(encoded.input.is_intersections.sizes(), (std::vector<int64_t>{0}));
  EXPECT_EQ(encoded.input.lane_actor_index.sizes(), (std::vector<int64_t>{2, 0}));
  EXPECT_EQ(encoded.input.lane_actor_vectors.sizes(), (std::vector<int64_t>{0, 2}));
}

// 3.4: agent-frame inputs do not depend on which agent is the reference. Rebuild a real scene
// around another focal agent and compare each node's own displacements in its agent frame.
TEST(PreprocessSceneTest, GivesTheSameAgentFrameInputsForAnotherReferenceAgent) {
  const std::filesystem::path path =
      FixturePath("data/av2/0a1e6f0a-1817-4a98-b02e-db8c9327d151/scenario.csv");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data missing: " << path;
  absl::StatusOr<ScenarioFile> file = ReadScenarioCsv(path);
  ASSERT_TRUE(file.ok()) << file.status();
  const EncodedScene original = Preprocess(file->scene);
  SceneInput moved = file->scene;
  for (AgentInput& agent : moved.agents) {
    if (agent.role == AgentRole::kFocal) agent.role = AgentRole::kScored;
  }
  const std::string new_reference = original.meta.nodes[3].track_id;
  for (AgentInput& agent : moved.agents) {
    if (agent.track_id == new_reference) agent.role = AgentRole::kFocal;
  }
  const EncodedScene rebuilt = Preprocess(moved);
  ASSERT_EQ(rebuilt.meta.nodes[0].track_id, new_reference);
  for (const SceneNode& a : original.meta.nodes) {
    const auto b = std::find_if(rebuilt.meta.nodes.begin(), rebuilt.meta.nodes.end(),
                                [&](const SceneNode& n) { return n.track_id == a.track_id; });
    ASSERT_NE(b, rebuilt.meta.nodes.end());
    // City-frame headings agree to float64 rounding of the frame round trip.
    EXPECT_LE(AngleDiff(a.heading_city_rad, b->heading_city_rad), 1e-12) << a.track_id;
    // Own displacements in the agent frame: float32 casts of values of a few metres, 1e-5 m.
    const int64_t i = &a - original.meta.nodes.data();
    const int64_t j = b - rebuilt.meta.nodes.begin();
    for (int t = 1; t < kHistorySteps; ++t) {
      const double ca = std::cos(a.rotate_angle_rad), sa = std::sin(a.rotate_angle_rad);
      const double cb = std::cos(b->rotate_angle_rad), sb = std::sin(b->rotate_angle_rad);
      const double ax = original.input.x[i][t][0].item<double>(),
                   ay = original.input.x[i][t][1].item<double>();
      const double bx = rebuilt.input.x[j][t][0].item<double>(),
                   by = rebuilt.input.x[j][t][1].item<double>();
      EXPECT_NEAR(ca * ax + sa * ay, cb * bx + sb * by, 1e-5) << a.track_id << " t=" << t;
      EXPECT_NEAR(-sa * ax + ca * ay, -sb * bx + cb * by, 1e-5) << a.track_id << " t=" << t;
    }
  }
}

}  // namespace
}  // namespace hivt::scene
