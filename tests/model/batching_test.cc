// Scene-graph batching: several scenes in one forward give each scene's own outputs.
#include "model/batching.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include "model/fixture_cases.h"
#include "model/hivt_model.h"
#include "model/parity.h"

namespace hivt::model {
namespace {

using testing::FixtureCase;

// Batching only reorders float sums (the reference saw one ulp, 6e-8); a wrong offset would
// move outputs by far more.
constexpr double kTolerance = 1e-5;

double MaxAbsDiff(const at::Tensor& a, const at::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

// One agent and no lanes: the smallest scene the model accepts.
HivtInput LoneAgentScene(const HivtOptions& options) {
  const int64_t steps = options.historical_steps;
  HivtInput scene;
  scene.x = at::full({1, steps, 2}, 0.5f);
  scene.x.select(1, 0).zero_();
  scene.positions = at::zeros({1, steps + options.future_steps, 2});
  scene.positions.narrow(1, 0, steps).copy_(at::cumsum(scene.x, 1));
  scene.edge_index = at::empty({2, 0}, at::kLong);
  scene.padding_mask = at::zeros({1, steps + options.future_steps}, at::kBool);
  scene.bos_mask = at::zeros({1, steps}, at::kBool);
  scene.bos_mask[0][0] = true;
  scene.rotate_angles = at::full({1}, 0.785f);
  scene.lane_vectors = at::empty({0, 2});
  scene.is_intersections = at::empty({0}, at::kByte);
  scene.turn_directions = at::empty({0}, at::kByte);
  scene.traffic_controls = at::empty({0}, at::kByte);
  scene.lane_actor_index = at::empty({2, 0}, at::kLong);
  scene.lane_actor_vectors = at::empty({0, 2});
  return scene;
}

// Cases a and b share their weights: a has one scene, b three; with a lone agent between them
// the batch holds five scenes (agents 0-7, 8, 9-14, 15-23, 24-27).
class FixtureBatchTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<ParityCase> a = LoadParityCase(FixtureCase("a_hivt64_av1_single"));
    absl::StatusOr<ParityCase> b = LoadParityCase(FixtureCase("b_hivt64_av1_batch3"));
    if (!a.ok() || !b.ok()) {
      GTEST_SKIP() << "fixtures a/b unavailable: " << a.status() << " " << b.status();
    }
    absl::StatusOr<std::unique_ptr<HivtModel>> model =
        HivtModel::Create(a->options, a->weights_path);
    ASSERT_TRUE(model.ok()) << model.status();
    a_ = *std::move(a);
    b_ = *std::move(b);
    model_ = *std::move(model);
    lone_ = LoneAgentScene(a_.options);
    absl::StatusOr<HivtInput> batch = BatchInputs({a_.input, lone_, b_.input});
    ASSERT_TRUE(batch.ok()) << batch.status();
    batch_ = *std::move(batch);
  }

  ParityCase a_, b_;
  std::unique_ptr<HivtModel> model_;
  HivtInput lone_;
  HivtInput batch_;
};

TEST_F(FixtureBatchTest, BatchedForwardEqualsEachSceneAlone) {
  EXPECT_TRUE(batch_.ptr.equal(at::tensor({0, 8, 9, 15, 24, 28}, at::kLong))) << batch_.ptr;
  absl::StatusOr<HivtOutput> batched = model_->Forward(batch_);
  ASSERT_TRUE(batched.ok()) << batched.status();
  const std::vector<HivtOutput> scenes = SplitOutput(*batched, batch_.ptr);
  ASSERT_EQ(scenes.size(), 5u);

  absl::StatusOr<HivtOutput> alone_a = model_->Forward(a_.input);
  absl::StatusOr<HivtOutput> alone_lone = model_->Forward(lone_);
  absl::StatusOr<HivtOutput> alone_b = model_->Forward(b_.input);
  ASSERT_TRUE(alone_a.ok() && alone_lone.ok() && alone_b.ok());
  EXPECT_LE(MaxAbsDiff(scenes[0].y_hat, alone_a->y_hat), kTolerance) << "scene a";
  EXPECT_LE(MaxAbsDiff(scenes[0].pi, alone_a->pi), kTolerance) << "scene a";
  EXPECT_LE(MaxAbsDiff(scenes[1].y_hat, alone_lone->y_hat), kTolerance) << "lone agent";
  EXPECT_LE(MaxAbsDiff(scenes[1].pi, alone_lone->pi), kTolerance) << "lone agent";
  const std::vector<HivtOutput> b_scenes = SplitOutput(*alone_b, b_.input.ptr);
  for (size_t s = 0; s < b_scenes.size(); ++s) {
    EXPECT_LE(MaxAbsDiff(scenes[2 + s].y_hat, b_scenes[s].y_hat), kTolerance) << "b scene " << s;
    EXPECT_LE(MaxAbsDiff(scenes[2 + s].pi, b_scenes[s].pi), kTolerance) << "b scene " << s;
  }
  EXPECT_TRUE(at::isfinite(scenes[1].y_hat).all().item<bool>()) << "lone agent";
}

// Restores libtorch's process-wide intra-op thread count when a test changes it.
class ThreadCountRestorer {
 public:
  ThreadCountRestorer() : threads_(at::get_num_threads()) {}
  ~ThreadCountRestorer() { at::set_num_threads(threads_); }

 private:
  int threads_;
};

// With two threads a batch runs as one forward per group of scenes, and a single scene's local
// encoder as one pass per group of agents, each on its own thread: the outputs must not move.
TEST_F(FixtureBatchTest, ThreadsSplitScenesAndAgentsWithoutChangingTheOutputs) {
  const ThreadCountRestorer restorer;
  for (const HivtInput* input : {&batch_, &a_.input}) {
    at::set_num_threads(1);
    absl::StatusOr<HivtOutput> one = model_->Forward(*input);
    at::set_num_threads(2);
    absl::StatusOr<HivtOutput> two = model_->Forward(*input);
    ASSERT_TRUE(one.ok() && two.ok());
    EXPECT_LE(MaxAbsDiff(one->y_hat, two->y_hat), kTolerance) << input->x.size(0) << " agents";
    EXPECT_LE(MaxAbsDiff(one->pi, two->pi), kTolerance) << input->x.size(0) << " agents";
  }
}

TEST_F(FixtureBatchTest, SlicedScenesGiveTheirRowsOfTheBatchedForward) {
  const ThreadCountRestorer restorer;
  at::set_num_threads(1);  // one forward of the whole batch to compare with
  absl::StatusOr<HivtOutput> whole = model_->Forward(batch_);
  ASSERT_TRUE(whole.ok()) << whole.status();
  // Scenes 1..3: the lone agent and b's first two scenes, agents [8, 24).
  const HivtInput slice = SliceScenes(batch_, 1, 4);
  EXPECT_TRUE(slice.ptr.equal(at::tensor({0, 1, 7, 16}, at::kLong))) << slice.ptr;
  EXPECT_EQ(slice.x.size(0), 16);
  EXPECT_EQ(slice.edge_index.min().item<int64_t>(), 1);  // the lone agent has no pairs
  EXPECT_EQ(slice.edge_index.max().item<int64_t>(), 15);
  absl::StatusOr<HivtOutput> sliced = model_->Forward(slice);
  ASSERT_TRUE(sliced.ok()) << sliced.status();
  EXPECT_LE(MaxAbsDiff(sliced->y_hat, whole->y_hat.narrow(1, 8, 16)), kTolerance);
  EXPECT_LE(MaxAbsDiff(sliced->pi, whole->pi.narrow(0, 8, 16)), kTolerance);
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
