// The message-passing kernels: pass planning and per-target softmax attention.
#include "model/graph_ops.h"

#include <cmath>

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

namespace hivt::model {
namespace {

TEST(GraphOpsTest, PassesHoldWholeGroupsUpToTheBudget) {
  // Groups of 3, 0, 4, 10 and 2 edges.
  const std::vector<EdgePass> passes = PlanEdgePasses({3, 3, 7, 17, 19}, /*max_edges=*/8);
  ASSERT_EQ(passes.size(), 3u);
  EXPECT_EQ(passes[0].first_group, 0);
  EXPECT_EQ(passes[0].end_group, 3);
  EXPECT_EQ(passes[0].end_edge, 7);
  EXPECT_EQ(passes[1].first_group, 3);  // larger than the budget: alone
  EXPECT_EQ(passes[1].first_edge, 7);
  EXPECT_EQ(passes[1].end_edge, 17);
  EXPECT_EQ(passes[2].first_group, 4);
  EXPECT_EQ(passes[2].end_edge, 19);
}

TEST(GraphOpsTest, BudgetOfOneRunsEachGroupAlone) {
  EXPECT_EQ(PlanEdgePasses({2, 4, 6}, /*max_edges=*/1).size(), 3u);
  EXPECT_TRUE(PlanEdgePasses({}, /*max_edges=*/1).empty());
}

// Each target's aggregate, head by head, as a softmax over its incoming edges written out
// directly, for `heads` heads of `head_dim`. Queries are node rows picked per edge, keys and
// values strided views of one projection, as the encoders pass them.
void ExpectSoftmaxOverIncomingEdges(int64_t heads, int64_t head_dim) {
  at::manual_seed(3);
  const int64_t dim = heads * head_dim;
  const at::Tensor queries = at::randn({4, 3 * dim}).narrow(1, 0, dim);
  const at::Tensor query_index = at::tensor({3, 0, 3, 2, 0, 1}, at::kLong);
  const at::Tensor key_value = at::randn({6, 2 * dim});
  const at::Tensor key = key_value.narrow(1, 0, dim);
  const at::Tensor value = key_value.narrow(1, dim, dim);
  const at::Tensor target = at::tensor({1, 0, 1, 1, 0, 2}, at::kLong);
  at::Tensor aggregate = at::zeros({4, dim});
  AttendOverEdges(queries, query_index, key, value, target, heads, /*dropout=*/0.0, aggregate);
  const at::Tensor query = queries.index_select(0, query_index);
  for (int64_t node = 0; node < 4; ++node) {
    const at::Tensor edges = (target == node).nonzero().squeeze(1);
    for (int64_t h = 0; h < heads; ++h) {
      const at::Tensor q = query.index_select(0, edges).narrow(1, h * head_dim, head_dim);
      const at::Tensor k = key.index_select(0, edges).narrow(1, h * head_dim, head_dim);
      const at::Tensor v = value.index_select(0, edges).narrow(1, h * head_dim, head_dim);
      const at::Tensor weights =
          at::softmax((q * k).sum(1) / std::sqrt(static_cast<double>(head_dim)), 0);
      const at::Tensor expected = (v * weights.unsqueeze(1)).sum(0);  // zeros without edges
      EXPECT_TRUE(
          at::allclose(aggregate[node].narrow(0, h * head_dim, head_dim), expected, 1e-5, 1e-6))
          << "node " << node << " head " << h << ": " << aggregate[node] << " vs " << expected;
    }
  }
}

TEST(GraphOpsTest, AttentionIsASoftmaxOverEachTargetsIncomingEdgesWithAutograd) {
  ASSERT_TRUE(at::GradMode::is_enabled());  // ATen's operations
  ExpectSoftmaxOverIncomingEdges(/*heads=*/2, /*head_dim=*/2);
}

TEST(GraphOpsTest, FusedAttentionIsTheSameSoftmaxForAnyHeadWidth) {
  c10::InferenceMode guard;
  ExpectSoftmaxOverIncomingEdges(/*heads=*/2, /*head_dim=*/3);  // plain loops
  ExpectSoftmaxOverIncomingEdges(/*heads=*/3, /*head_dim=*/8);  // 8-wide where the CPU can
  ExpectSoftmaxOverIncomingEdges(/*heads=*/2, /*head_dim=*/16);
}

TEST(GraphOpsTest, FusedAttentionAddsToWhatTheAggregateHolds) {
  c10::InferenceMode guard;
  at::manual_seed(4);
  const at::Tensor queries = at::randn({3, 16});
  const at::Tensor index = at::tensor({0, 1, 2, 1}, at::kLong);
  const at::Tensor key = at::randn({4, 16});
  const at::Tensor value = at::randn({4, 16});
  const at::Tensor target = at::tensor({0, 0, 1, 1}, at::kLong);
  at::Tensor from_zero = at::zeros({2, 16});
  AttendOverEdges(queries, index, key, value, target, 2, 0.0, from_zero);
  const at::Tensor start = at::randn({2, 16});
  at::Tensor from_start = start.clone();
  AttendOverEdges(queries, index, key, value, target, 2, 0.0, from_start);
  EXPECT_TRUE(at::allclose(from_start, start + from_zero, 1e-6, 1e-6));
}

TEST(GraphOpsTest, RowsRotateIntoEachRowsFrameAsTheMatrixProduct) {
  at::manual_seed(5);
  const at::Tensor vectors = at::randn({6, 3, 2});
  const at::Tensor frames = RotationMatrices(at::randn({6}));
  const at::Tensor expected = at::bmm(vectors, frames).view({6, 6});  // the reference's v @ R
  EXPECT_TRUE(at::allclose(RotateRows(vectors, frames), expected, 1e-6, 1e-6));  // ATen's ops
  c10::InferenceMode guard;
  EXPECT_TRUE(at::allclose(RotateRows(vectors, frames), expected, 1e-6, 1e-6));  // one loop
  EXPECT_TRUE(at::allclose(RotateRows(vectors.transpose(0, 1).contiguous().transpose(0, 1), frames),
                           expected, 1e-6, 1e-6));
  EXPECT_TRUE(RotateRows(vectors, at::Tensor()).equal(vectors.view({6, 6})));
}

TEST(GraphOpsTest, TargetPlanSortsStablyOnlyWhenSplit) {
  const at::Tensor target = at::tensor({2, 0, 2, 1, 0}, at::kLong);
  EXPECT_FALSE(PlanByTarget(target, 3, /*max_edges=*/5).order.defined());
  const TargetPlan plan = PlanByTarget(target, 3, /*max_edges=*/2);
  ASSERT_TRUE(plan.order.defined());
  EXPECT_TRUE(plan.order.equal(at::tensor({1, 4, 3, 0, 2}, at::kLong))) << plan.order;
  ASSERT_EQ(plan.passes.size(), 3u);
}

}  // namespace
}  // namespace hivt::model
