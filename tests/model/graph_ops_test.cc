// The message-passing kernels: pass planning and per-target softmax attention.
#include "model/graph_ops.h"

#include <ATen/ATen.h>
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

TEST(GraphOpsTest, AttentionIsASoftmaxOverEachTargetsIncomingEdges) {
  at::manual_seed(3);
  const int64_t heads = 2;
  const at::Tensor query = at::randn({5, 4});
  const at::Tensor key = at::randn({5, 4});
  const at::Tensor value = at::randn({5, 4});
  const at::Tensor target = at::tensor({1, 0, 1, 1, 0}, at::kLong);
  at::Tensor aggregate = at::zeros({3, 4});
  AttendOverEdges(query, key, value, target, heads, /*dropout=*/0.0, aggregate);
  for (int64_t node = 0; node < 3; ++node) {
    const at::Tensor edges = (target == node).nonzero().squeeze(1);
    for (int64_t h = 0; h < heads; ++h) {
      const at::Tensor q = query.index_select(0, edges).narrow(1, 2 * h, 2);
      const at::Tensor k = key.index_select(0, edges).narrow(1, 2 * h, 2);
      const at::Tensor v = value.index_select(0, edges).narrow(1, 2 * h, 2);
      const at::Tensor weights = at::softmax((q * k).sum(1) / std::sqrt(2.0), 0);
      const at::Tensor expected = (v * weights.unsqueeze(1)).sum(0);
      EXPECT_TRUE(at::allclose(aggregate[node].narrow(0, 2 * h, 2), expected, 1e-6, 1e-6))
          << "node " << node << " head " << h;
    }
  }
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
