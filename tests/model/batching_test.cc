// Scene-graph batching: several scenes in one forward give each scene its own outputs.
#include "model/batching.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "model/fixture_cases.h"
#include "model/hivt_model.h"
#include "model/parity.h"
#include "model/test_scenes.h"

namespace hivt::model {
namespace {

using testing::FixtureCase;
using testing::FixtureScenes;
using testing::LoneAgentScene;

// Batching only reorders float sums (the reference saw one ulp, 6e-8); a wrong offset would
// move outputs by far more.
constexpr double kTolerance = 1e-5;

double MaxAbsDiff(const at::Tensor& a, const at::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

// Fixture b is a batch of three scenes; cut into them and batched again it is the same batch.
TEST(BatchingTest, BatchingTheFixtureScenesGivesTheFixtureBatch) {
  absl::StatusOr<ParityCase> b = LoadParityCase(FixtureCase("b_hivt64_av1_batch3"));
  if (!b.ok()) GTEST_SKIP() << "fixture b unavailable: " << b.status();
  absl::StatusOr<std::vector<HivtInput>> scenes = FixtureScenes(FixtureCase("b_hivt64_av1_batch3"));
  ASSERT_TRUE(scenes.ok()) << scenes.status();
  ASSERT_EQ(scenes->size(), 3u);
  absl::StatusOr<HivtInput> batch = BatchInputs(*scenes);
  ASSERT_TRUE(batch.ok()) << batch.status();
  EXPECT_TRUE(batch->ptr.equal(b->input.ptr)) << batch->ptr;
  EXPECT_TRUE(batch->edge_index.equal(b->input.edge_index));
  EXPECT_TRUE(batch->lane_actor_index.equal(b->input.lane_actor_index));
  EXPECT_TRUE(batch->lane_vectors.equal(b->input.lane_vectors));
  EXPECT_TRUE(batch->x.equal(b->input.x));
}

// Training runs one forward of a batch. Cases a and b share their weights: a has one scene, b
// three; with a lone agent between them the batch holds five scenes.
TEST(BatchingTest, ABatchedForwardGivesEachSceneTheRowsOfItsForwardAlone) {
  absl::StatusOr<ParityCase> a = LoadParityCase(FixtureCase("a_hivt64_av1_single"));
  absl::StatusOr<std::vector<HivtInput>> b_scenes =
      FixtureScenes(FixtureCase("b_hivt64_av1_batch3"));
  if (!a.ok() || !b_scenes.ok()) {
    GTEST_SKIP() << "fixtures a/b unavailable: " << a.status() << " " << b_scenes.status();
  }
  absl::StatusOr<std::unique_ptr<HivtModel>> model = HivtModel::Create(a->options, a->weights_path);
  ASSERT_TRUE(model.ok()) << model.status();
  std::vector<HivtInput> scenes = {a->input, LoneAgentScene(a->options)};
  scenes.insert(scenes.end(), b_scenes->begin(), b_scenes->end());
  absl::StatusOr<HivtInput> batch = BatchInputs(scenes);
  ASSERT_TRUE(batch.ok()) << batch.status();
  EXPECT_TRUE(batch->ptr.equal(at::tensor({0, 8, 9, 15, 24, 28}, at::kLong))) << batch->ptr;

  absl::StatusOr<HivtOutput> batched = (*model)->Forward(*batch);
  ASSERT_TRUE(batched.ok()) << batched.status();
  for (size_t s = 0; s < scenes.size(); ++s) {
    absl::StatusOr<HivtOutput> alone = (*model)->Forward(scenes[s]);
    ASSERT_TRUE(alone.ok()) << alone.status();
    const int64_t first = batch->ptr[s].item<int64_t>();
    const int64_t agents = scenes[s].x.size(0);
    EXPECT_LE(MaxAbsDiff(batched->y_hat.narrow(1, first, agents), alone->y_hat), kTolerance)
        << "scene " << s;
    EXPECT_LE(MaxAbsDiff(batched->pi.narrow(0, first, agents), alone->pi), kTolerance)
        << "scene " << s;
  }
  EXPECT_TRUE(at::isfinite(batched->y_hat).all().item<bool>());
}

TEST(BatchingTest, OffsetsEdgeAndLaneActorIndices) {
  HivtOptions options;
  options.historical_steps = 3;
  HivtInput first = LoneAgentScene(options);
  first.lane_vectors = at::ones({2, 2});
  first.is_intersections = at::zeros({2}, at::kByte);
  first.turn_directions = at::zeros({2}, at::kByte);
  first.traffic_controls = at::zeros({2}, at::kByte);
  first.lane_actor_index = at::tensor({0, 1, 0, 0}, at::kLong).view({2, 2});
  first.lane_actor_vectors = at::ones({2, 2});
  HivtInput second = first;
  absl::StatusOr<HivtInput> batch = BatchInputs({first, second});
  ASSERT_TRUE(batch.ok()) << batch.status();
  EXPECT_TRUE(
      batch->lane_actor_index.equal(at::tensor({0, 1, 2, 3, 0, 0, 1, 1}, at::kLong).view({2, 4})))
      << batch->lane_actor_index;
  EXPECT_EQ(batch->x.size(0), 2);
}

TEST(BatchingTest, EmptyBatchIsAnError) {
  EXPECT_EQ(BatchInputs({}).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace hivt::model
