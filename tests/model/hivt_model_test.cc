// HivtModel: input validation, class input, map_radius, the smallest scenes, and a span of
// scenes in one call (ForwardScenes).
#include "model/hivt_model.h"

#include <cmath>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "model/fixture_cases.h"
#include "model/parity.h"
#include "model/test_scenes.h"
#include "model/weights.h"

namespace hivt::model {
namespace {

using testing::FixtureCase;
using testing::FixtureScenes;
using ::testing::HasSubstr;
using testing::LoneAgentScene;
using testing::ThreadCountRestorer;

constexpr double kTolerance = 1e-4;  // as in parity_test.cc

class HivtModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<ParityCase> parity_case = LoadParityCase(FixtureCase("a_hivt64_av1_single"));
    if (!parity_case.ok()) GTEST_SKIP() << "fixture a unavailable: " << parity_case.status();
    case_ = *std::move(parity_case);
    absl::StatusOr<TensorDict> weights = LoadTensorDict(case_.weights_path);
    ASSERT_TRUE(weights.ok()) << weights.status();
    weights_ = *std::move(weights);
  }

  // Fixture a's weights plus a class table, with class input on.
  absl::StatusOr<std::unique_ptr<HivtModel>> ClassInputModel(const at::Tensor& table) {
    HivtOptions options = case_.options;
    options.class_input = true;
    TensorDict weights = weights_;
    weights.emplace_back("local_encoder.aa_encoder.type_embed.weight", table);
    return HivtModel::Create(options, weights);
  }

  double MaxAbsDiff(const at::Tensor& ours, const std::string& reference) {
    return (ours - *FindTensor(case_.expected, reference)).abs().max().item<double>();
  }

  ParityCase case_;
  TensorDict weights_;
};

TEST_F(HivtModelTest, ClassInputWithZeroTableGivesTheOfficialOutput) {
  absl::StatusOr<std::unique_ptr<HivtModel>> model = ClassInputModel(at::zeros({10, 64}));
  ASSERT_TRUE(model.ok()) << model.status();
  HivtInput input = case_.input;
  input.agent_type = at::tensor({0, 1, 0, 2, 0, 9, 4, 1}, at::kLong);
  absl::StatusOr<HivtOutput> output = (*model)->Forward(input);
  ASSERT_TRUE(output.ok()) << output.status();
  EXPECT_LE(MaxAbsDiff(output->y_hat, "y_hat"), kTolerance);
}

// With one class row set to a constant c and every agent of that class, the class input is the
// same as adding c to the centre embeddings, BOS tokens included (spec 5): compare against the
// plain model with c folded into bos_token and the last bias of center_embed.
TEST_F(HivtModelTest, ClassInputAddsTheClassRowToEveryStepsCentreEmbedding) {
  const at::Tensor row = at::linspace(-0.3, 0.3, 64);
  at::Tensor table = at::zeros({10, 64});
  table[3] = row;
  absl::StatusOr<std::unique_ptr<HivtModel>> with_class = ClassInputModel(table);
  ASSERT_TRUE(with_class.ok()) << with_class.status();
  HivtInput input = case_.input;
  input.agent_type = at::full({8}, 3, at::kLong);
  absl::StatusOr<HivtOutput> class_output = (*with_class)->ForwardWithIntermediates(input);
  ASSERT_TRUE(class_output.ok()) << class_output.status();

  TensorDict folded = weights_;
  for (auto& [name, tensor] : folded) {
    if (name == "local_encoder.aa_encoder.bos_token" ||
        name == "local_encoder.aa_encoder.center_embed.embed.7.bias") {
      tensor = tensor + row;
    }
  }
  absl::StatusOr<std::unique_ptr<HivtModel>> plain = HivtModel::Create(case_.options, folded);
  ASSERT_TRUE(plain.ok()) << plain.status();
  absl::StatusOr<HivtOutput> plain_output = (*plain)->ForwardWithIntermediates(case_.input);
  ASSERT_TRUE(plain_output.ok()) << plain_output.status();
  EXPECT_LE((class_output->y_hat - plain_output->y_hat).abs().max().item<double>(), 1e-5);
  EXPECT_GT(MaxAbsDiff(class_output->y_hat, "y_hat"), 1e-3) << "the class must matter";
}

TEST_F(HivtModelTest, ClassInputNeedsAgentTypesInRange) {
  absl::StatusOr<std::unique_ptr<HivtModel>> model = ClassInputModel(at::zeros({10, 64}));
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_THAT((*model)->Forward(case_.input).status().message(),
              HasSubstr("input.agent_type: missing"));
  HivtInput input = case_.input;
  input.agent_type = at::full({8}, 10, at::kLong);
  EXPECT_THAT((*model)->Forward(input).status().message(),
              HasSubstr("input.agent_type: values in [10, 10], expected [0, 10)"));
}

TEST_F(HivtModelTest, MalformedInputIsInvalidArgumentNamingTheField) {
  absl::StatusOr<std::unique_ptr<HivtModel>> model =
      HivtModel::Create(case_.options, case_.weights_path);
  ASSERT_TRUE(model.ok()) << model.status();
  HivtInput input = case_.input;
  input.edge_index = input.edge_index.clone();
  input.edge_index[0][0] = 8;
  absl::Status status = (*model)->Forward(input).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("input.edge_index: values in [0, 8], expected [0, 8)"));

  input = case_.input;
  input.x = input.x.to(at::kDouble);
  EXPECT_THAT((*model)->Forward(input).status().message(),
              HasSubstr("input.x: dtype Double, expected Float"));

  input = case_.input;
  input.bos_mask = input.bos_mask.narrow(1, 0, 5);
  EXPECT_THAT((*model)->Forward(input).status().message(),
              HasSubstr("input.bos_mask: shape [8, 5], expected [8, 20]"));

  input = case_.input;
  input.turn_directions = at::full_like(input.turn_directions, 3);
  EXPECT_THAT((*model)->Forward(input).status().message(),
              HasSubstr("input.turn_directions: values in [3, 3], expected [0, 3)"));
}

// The program applies its threads (model::ConfigureRuntime); loading a model changes nothing.
TEST_F(HivtModelTest, CreatingAModelLeavesTheProcessThreadCountAlone) {
  const ThreadCountRestorer restorer;
  const int before = at::get_num_threads();
  ASSERT_TRUE(HivtModel::Create(case_.options, weights_).ok());
  EXPECT_EQ(at::get_num_threads(), before);
}

TEST_F(HivtModelTest, MapRadiusFiltersTheLanePairs) {
  HivtOptions options = case_.options;
  options.map_radius = 20.0;
  absl::StatusOr<std::unique_ptr<HivtModel>> model = HivtModel::Create(options, weights_);
  ASSERT_TRUE(model.ok()) << model.status();
  absl::StatusOr<HivtOutput> output = (*model)->ForwardWithIntermediates(case_.input);
  ASSERT_TRUE(output.ok()) << output.status();
  const at::Tensor kept = *FindTensor(output->intermediates, "al_edge_index");
  const at::Tensor norms = at::linalg_vector_norm(case_.input.lane_actor_vectors, 2, {-1});
  EXPECT_EQ(kept.size(1), norms.lt(20.0).sum().item<int64_t>());
  EXPECT_LT(kept.size(1), case_.input.lane_actor_index.size(1));
  // The agent-agent graph still uses local_radius.
  EXPECT_TRUE(FindTensor(output->intermediates, "aa_edge_index")
                  ->equal(*FindTensor(case_.expected, "aa_edge_index")));
  EXPECT_GT(MaxAbsDiff(output->y_hat, "y_hat"), 1e-4);
}

TEST_F(HivtModelTest, SceneWithoutLanesOrNeighboursRuns) {
  absl::StatusOr<std::unique_ptr<HivtModel>> model = HivtModel::Create(case_.options, weights_);
  ASSERT_TRUE(model.ok()) << model.status();
  HivtInput input = case_.input;
  input.lane_vectors = at::empty({0, 2});
  input.is_intersections = at::empty({0}, at::kByte);
  input.turn_directions = at::empty({0}, at::kByte);
  input.traffic_controls = at::empty({0}, at::kByte);
  input.lane_actor_index = at::empty({2, 0}, at::kLong);
  input.lane_actor_vectors = at::empty({0, 2});
  input.edge_index = at::empty({2, 0}, at::kLong);
  absl::StatusOr<HivtOutput> output = (*model)->Forward(input);
  ASSERT_TRUE(output.ok()) << output.status();
  EXPECT_EQ(output->y_hat.sizes(), (std::vector<int64_t>{6, 8, 30, 4}));
  EXPECT_TRUE(at::isfinite(output->y_hat).all().item<bool>());
  EXPECT_TRUE((output->y_hat.narrow(-1, 2, 2) > 0).all().item<bool>()) << "scales are positive";
}

// Scenes a (8 agents), a lone agent, and b's three (6, 9 and 4 agents), all with a's weights
// (b's are the same), each with its forward alone at one thread.
class ForwardScenesTest : public ::testing::Test {
 protected:
  // Scenes share no edge, so only float summation order differs from a scene's forward alone.
  static constexpr double kSceneTolerance = 1e-5;

  void SetUp() override {
    absl::StatusOr<ParityCase> a = LoadParityCase(FixtureCase("a_hivt64_av1_single"));
    absl::StatusOr<std::vector<HivtInput>> b = FixtureScenes(FixtureCase("b_hivt64_av1_batch3"));
    if (!a.ok() || !b.ok()) {
      GTEST_SKIP() << "fixtures a/b unavailable: " << a.status() << " " << b.status();
    }
    absl::StatusOr<std::unique_ptr<HivtModel>> model =
        HivtModel::Create(a->options, a->weights_path);
    ASSERT_TRUE(model.ok()) << model.status();
    model_ = *std::move(model);
    scenes_ = {a->input, LoneAgentScene(a->options)};
    scenes_.insert(scenes_.end(), b->begin(), b->end());
    at::set_num_threads(1);
    for (const HivtInput& scene : scenes_) {
      absl::StatusOr<HivtOutput> alone = model_->Forward(scene);
      ASSERT_TRUE(alone.ok()) << alone.status();
      alone_.push_back(*std::move(alone));
    }
  }

  // `output` is scene `s`'s forward alone.
  void ExpectAlone(const absl::StatusOr<HivtOutput>& output, size_t s, const std::string& what) {
    ASSERT_TRUE(output.ok()) << what << ": " << output.status();
    ASSERT_EQ(output->y_hat.sizes(), alone_[s].y_hat.sizes()) << what;
    ASSERT_EQ(output->pi.sizes(), alone_[s].pi.sizes()) << what;
    EXPECT_LE((output->y_hat - alone_[s].y_hat).abs().max().item<double>(), kSceneTolerance)
        << what;
    EXPECT_LE((output->pi - alone_[s].pi).abs().max().item<double>(), kSceneTolerance) << what;
  }

  const ThreadCountRestorer restorer_;
  std::unique_ptr<HivtModel> model_;
  std::vector<HivtInput> scenes_;
  std::vector<HivtOutput> alone_;
};

TEST_F(ForwardScenesTest, EachSceneGetsItsForwardAloneWhateverTheThreadsAndTheOrder) {
  const std::vector<std::vector<size_t>> orders = {
      {0, 1, 2, 3, 4}, {4, 3, 2, 1, 0}, {2, 0, 4, 1, 3}};
  for (const int threads : {1, 2, 4}) {
    at::set_num_threads(threads);
    for (const std::vector<size_t>& order : orders) {
      std::vector<HivtInput> scenes;
      for (const size_t s : order) scenes.push_back(scenes_[s]);
      const std::vector<absl::StatusOr<HivtOutput>> outputs = model_->ForwardScenes(scenes);
      ASSERT_EQ(outputs.size(), order.size());
      for (size_t i = 0; i < order.size(); ++i) {
        ExpectAlone(outputs[i], order[i],
                    absl::StrCat(threads, " threads, scene ", order[i], " at ", i));
      }
    }
  }
}

// The official model ran b's scenes as one batch; split per scene, our outputs match its rows.
TEST_F(ForwardScenesTest, TheFixtureBatchsScenesMatchTheReference) {
  absl::StatusOr<ParityCase> b = LoadParityCase(FixtureCase("b_hivt64_av1_batch3"));
  ASSERT_TRUE(b.ok()) << b.status();
  at::set_num_threads(2);
  const std::vector<HivtInput> scenes(scenes_.begin() + 2, scenes_.end());
  const std::vector<absl::StatusOr<HivtOutput>> outputs = model_->ForwardScenes(scenes);
  ASSERT_EQ(outputs.size(), 3u);
  const at::Tensor& y_hat = *FindTensor(b->expected, "y_hat");
  const at::Tensor& pi = *FindTensor(b->expected, "pi");
  int64_t first = 0;
  for (size_t s = 0; s < outputs.size(); ++s) {
    ASSERT_TRUE(outputs[s].ok()) << outputs[s].status();
    const int64_t agents = scenes[s].x.size(0);
    EXPECT_LE((outputs[s]->y_hat - y_hat.narrow(1, first, agents)).abs().max().item<double>(),
              kTolerance)
        << "scene " << s;
    EXPECT_LE((outputs[s]->pi - pi.narrow(0, first, agents)).abs().max().item<double>(), kTolerance)
        << "scene " << s;
    first += agents;
  }
  EXPECT_EQ(first, y_hat.size(1));
}

// NaN histories make the scene's whole output NaN; its group's other scenes share no edge with it.
TEST_F(ForwardScenesTest, ANonFiniteSceneFailsAloneAndTheOthersKeepTheirOutputs) {
  std::vector<HivtInput> scenes = scenes_;
  scenes[2].x = at::full_like(scenes[2].x, std::nanf(""));
  for (const int threads : {1, 2}) {
    at::set_num_threads(threads);
    const std::vector<absl::StatusOr<HivtOutput>> outputs = model_->ForwardScenes(scenes);
    ASSERT_EQ(outputs.size(), scenes.size());
    EXPECT_EQ(outputs[2].status().code(), absl::StatusCode::kInternal) << threads << " threads";
    EXPECT_THAT(outputs[2].status().message(), HasSubstr("non-finite output"));
    for (const size_t s : {0, 1, 3, 4}) {
      ExpectAlone(outputs[s], s, absl::StrCat(threads, " threads, scene ", s));
    }
  }
}

TEST_F(ForwardScenesTest, ASceneWhoseInputDoesNotFitFailsAloneNamingTheField) {
  std::vector<HivtInput> scenes = scenes_;
  scenes[3].edge_index = scenes[3].edge_index.clone();
  scenes[3].edge_index[0][0] = scenes[3].x.size(0);
  scenes[0].x = scenes[0].x.to(at::kDouble);
  at::set_num_threads(2);
  const std::vector<absl::StatusOr<HivtOutput>> outputs = model_->ForwardScenes(scenes);
  ASSERT_EQ(outputs.size(), scenes.size());
  EXPECT_EQ(outputs[3].status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(outputs[3].status().message(), HasSubstr("input.edge_index: values in [0, 9]"));
  EXPECT_EQ(outputs[0].status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(outputs[0].status().message(), HasSubstr("input.x: dtype Double"));
  for (const size_t s : {1, 2, 4}) ExpectAlone(outputs[s], s, absl::StrCat("scene ", s));
}

// Preprocessing gives histories only; fixtures carry the future steps too. Both run together.
TEST_F(ForwardScenesTest, ScenesWithAndWithoutFutureStepsRunTogether) {
  std::vector<HivtInput> scenes = scenes_;
  const int64_t steps = model_->Options().historical_steps;
  scenes[1].positions = scenes[1].positions.narrow(1, 0, steps);
  scenes[1].padding_mask = scenes[1].padding_mask.narrow(1, 0, steps);
  scenes[1].y = at::Tensor();
  const std::vector<absl::StatusOr<HivtOutput>> outputs = model_->ForwardScenes(scenes);
  ASSERT_EQ(outputs.size(), scenes.size());
  for (size_t s = 0; s < scenes.size(); ++s) ExpectAlone(outputs[s], s, absl::StrCat("scene ", s));
}

TEST_F(ForwardScenesTest, NoScenesGiveNoOutputs) { EXPECT_TRUE(model_->ForwardScenes({}).empty()); }

// With two threads one scene's local encoder runs as one pass per group of agents, each on its own
// thread: the outputs must not move.
TEST_F(ForwardScenesTest, TwoThreadsGiveASceneItsOneThreadForward) {
  at::set_num_threads(2);
  ExpectAlone(model_->Forward(scenes_[0]), 0, "Forward");
  ExpectAlone(model_->ForwardScenes({scenes_[0]}).front(), 0, "ForwardScenes");
}

}  // namespace
}  // namespace hivt::model
