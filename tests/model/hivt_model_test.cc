// HivtModel: input validation, class input, map_radius, and the smallest scenes.
#include "model/hivt_model.h"

#include <ATen/ATen.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "model/fixture_cases.h"
#include "model/parity.h"
#include "model/weights.h"

namespace hivt::model {
namespace {

using testing::FixtureCase;
using ::testing::HasSubstr;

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

}  // namespace
}  // namespace hivt::model
