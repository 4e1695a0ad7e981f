// Tests for scene/batching: the batch fixture of three scenes (section 9) and the empty batch.
#include "scene/batching.h"

#include <memory>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "model/tensor_dict.h"
#include "scene/features_fixtures.h"
#include "support/fixture_paths.h"

namespace hivt::scene {
namespace {

using ::hivt::testing::FixturePath;

// Fixture README: 1e-4 m on float tensors (float32 values up to ~300 m); everything else exact.
constexpr double kPositionTolM = 1e-4;

class BatchFixtureTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::filesystem::path path = FixturePath("fixtures/preprocess/batch/batch.pt");
    if (!std::filesystem::exists(path)) return;
    absl::StatusOr<model::TensorDict> expected = model::LoadTensorDict(path);
    ASSERT_TRUE(expected.ok()) << expected.status();
    expected_ = new model::TensorDict(*std::move(expected));
    std::vector<EncodedScene> scenes;
    // README: the data/av2 scenario, edge_cases, the no-map variant, in this order.
    for (const std::string name : {"0a1e6f0a-1817-4a98-b02e-db8c9327d151", "edge_cases",
                                   "0a1e6f0a-1817-4a98-b02e-db8c9327d151_nomap"}) {
      absl::StatusOr<std::unique_ptr<testing::FixtureScene>> scene =
          testing::LoadFixtureScene(name);
      ASSERT_TRUE(scene.ok()) << scene.status();
      scenes.push_back((*scene)->encoded);
    }
    absl::StatusOr<SceneBatch> batch = CollateScenes(scenes);
    ASSERT_TRUE(batch.ok()) << batch.status();
    batch_ = new SceneBatch(*std::move(batch));
  }
  static void TearDownTestSuite() {
    delete batch_;
    delete expected_;
    batch_ = nullptr;
    expected_ = nullptr;
  }
  void SetUp() override {
    if (batch_ == nullptr) GTEST_SKIP() << "shared fixture missing: fixtures/preprocess/batch";
  }

  static const at::Tensor& Expected(const char* name) {
    const at::Tensor* tensor = model::FindTensor(*expected_, name);
    EXPECT_NE(tensor, nullptr) << "batch.pt has no " << name;
    return *tensor;
  }
  static void ExpectEqual(const at::Tensor& actual, const char* name) {
    const at::Tensor& expected = Expected(name);
    ASSERT_EQ(actual.sizes(), expected.sizes()) << name;
    ASSERT_EQ(actual.scalar_type(), expected.scalar_type()) << name;
    EXPECT_TRUE(at::equal(actual, expected)) << name;
  }
  static void ExpectClose(const at::Tensor& actual, const char* name, double tolerance) {
    const at::Tensor& expected = Expected(name);
    ASSERT_EQ(actual.sizes(), expected.sizes()) << name;
    if (actual.numel() == 0) return;
    EXPECT_LE((actual.to(at::kDouble) - expected.to(at::kDouble)).abs().max().item<double>(),
              tolerance)
        << name;
  }

  static inline SceneBatch* batch_ = nullptr;
  static inline model::TensorDict* expected_ = nullptr;
};

TEST_F(BatchFixtureTest, CountsTheNodesOfEachSceneAndKeepsItsMetadata) {
  ExpectEqual(batch_->input.ptr, "ptr");
  EXPECT_EQ(static_cast<int64_t>(batch_->scenes.size()), Expected("num_graphs").item<int64_t>());
  EXPECT_EQ(batch_->input.x.size(0), Expected("num_nodes").item<int64_t>());
  for (size_t b = 0; b < batch_->scenes.size(); ++b) {
    const at::Tensor& ptr = Expected("ptr");
    EXPECT_EQ(static_cast<int64_t>(batch_->scenes[b].nodes.size()),
              (ptr[b + 1] - ptr[b]).item<int64_t>())
        << "scene " << b;
  }
}

TEST_F(BatchFixtureTest, OffsetsEdgeAndLaneActorIndicesByTheSceneOffsets) {
  ExpectEqual(batch_->input.edge_index, "edge_index");
  ExpectEqual(batch_->input.lane_actor_index, "lane_actor_index");
}

TEST_F(BatchFixtureTest, ConcatenatesTheNodeTensors) {
  ExpectClose(batch_->input.x, "x", kPositionTolM);
  ExpectClose(batch_->input.positions, "positions", kPositionTolM);
  ExpectClose(batch_->input.y, "y", kPositionTolM);
  ExpectClose(batch_->input.rotate_angles, "rotate_angles", 1e-6);  // rad; no angle near +-pi here
  ExpectEqual(batch_->input.padding_mask, "padding_mask");
  ExpectEqual(batch_->input.bos_mask, "bos_mask");
  ExpectEqual(batch_->input.agent_type, "agent_type");
}

TEST_F(BatchFixtureTest, ConcatenatesTheLaneTensors) {
  ExpectClose(batch_->input.lane_vectors, "lane_vectors", kPositionTolM);
  ExpectClose(batch_->input.lane_actor_vectors, "lane_actor_vectors", kPositionTolM);
  ExpectEqual(batch_->input.is_intersections, "is_intersections");
  ExpectEqual(batch_->input.turn_directions, "turn_directions");
  ExpectEqual(batch_->input.traffic_controls, "traffic_controls");
}

TEST(CollateScenesTest, RejectsAnEmptyBatch) {
  EXPECT_EQ(CollateScenes({}).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace hivt::scene
