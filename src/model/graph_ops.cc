#include "model/graph_ops.h"

#include <cmath>

#include <ATen/ATen.h>

namespace hivt::model {

std::vector<EdgePass> PlanEdgePasses(const std::vector<int64_t>& group_ends, int64_t max_edges) {
  std::vector<EdgePass> passes;
  EdgePass pass;
  int64_t group_begin_edge = 0;
  for (int64_t g = 0; g < static_cast<int64_t>(group_ends.size()); ++g) {
    const int64_t group_end_edge = group_ends[g];
    if (group_end_edge - pass.first_edge > max_edges && pass.end_group > pass.first_group) {
      passes.push_back(pass);
      pass = EdgePass{g, g, group_begin_edge, group_begin_edge};
    }
    pass.end_group = g + 1;
    pass.end_edge = group_end_edge;
    group_begin_edge = group_end_edge;
  }
  if (pass.end_group > pass.first_group) passes.push_back(pass);
  return passes;
}

TargetPlan PlanByTarget(const at::Tensor& target, int64_t num_targets, int64_t max_edges) {
  TargetPlan plan;
  const int64_t num_edges = target.size(0);
  if (num_edges <= max_edges) {
    plan.passes.push_back(EdgePass{0, num_targets, 0, num_edges});
    return plan;
  }
  plan.order = std::get<1>(at::sort(target, /*stable=*/true, /*dim=*/0, /*descending=*/false));
  const at::Tensor ends = at::bincount(target, {}, num_targets).cumsum(0).cpu();
  const int64_t* data = ends.data_ptr<int64_t>();
  plan.passes = PlanEdgePasses(std::vector<int64_t>(data, data + num_targets), max_edges);
  return plan;
}

void AttendOverEdges(const at::Tensor& query, const at::Tensor& key, const at::Tensor& value,
                     const at::Tensor& target, int64_t num_heads, double dropout,
                     at::Tensor& aggregate) {
  const int64_t num_edges = query.size(0);
  if (num_edges == 0) return;
  const int64_t dim = query.size(1);
  const int64_t head_dim = dim / num_heads;
  const int64_t num_targets = aggregate.size(0);
  at::Tensor scores = at::mul(query, key).view({num_edges, num_heads, head_dim}).sum(-1);
  scores.div_(std::sqrt(static_cast<double>(head_dim)));
  // Softmax per target and head; the max is only for stability (a constant per target, so no
  // gradient flows through it) and never read for targets without edges.
  const at::Tensor head_index = target.unsqueeze(1).expand({num_edges, num_heads});
  const at::Tensor max = at::zeros({num_targets, num_heads}, scores.options())
                             .scatter_reduce_(0, head_index, scores.detach(), "amax",
                                              /*include_self=*/false);
  at::Tensor weights = scores.sub_(max.index_select(0, target)).exp_();
  at::Tensor sums = at::zeros({num_targets, num_heads}, scores.options());
  sums.index_add_(0, target, weights).add_(1e-16);
  // exp_ keeps its result for the backward: divide out of place when autograd records.
  if (at::GradMode::is_enabled()) {
    weights = weights.div(sums.index_select(0, target));
  } else {
    weights.div_(sums.index_select(0, target));
  }
  if (dropout > 0.0) weights = at::dropout(weights, dropout, /*train=*/true);
  const at::Tensor messages =
      at::mul(value.view({num_edges, num_heads, head_dim}), weights.unsqueeze(-1));
  aggregate.index_add_(0, target, messages.view({num_edges, dim}));
}

at::Tensor DropoutIf(const at::Tensor& x, double p, bool training) {
  return training && p > 0.0 ? at::dropout(x, p, /*train=*/true) : x;
}

at::Tensor GatedUpdate(const at::Tensor& inputs, const at::Tensor& ih_weight,
                       const at::Tensor& ih_bias, const at::Tensor& hh, const at::Tensor& self) {
  const at::Tensor gate = at::linear(inputs, ih_weight, ih_bias).add_(hh).sigmoid_();
  return at::addcmul(inputs, gate, at::sub(self, inputs));
}

at::Tensor RotationMatrices(const at::Tensor& angles) {
  const at::Tensor cos = angles.cos();
  const at::Tensor sin = angles.sin();
  return at::stack({cos, -sin, sin, cos}, 1).view({angles.size(0), 2, 2});
}

at::Tensor RotateVectors(const at::Tensor& vectors, const at::Tensor& rotate_mat) {
  return at::mul(vectors.unsqueeze(-1), rotate_mat).sum(-2);
}

at::Tensor RotateRows(const at::Tensor& vectors, const at::Tensor& rotate_mat) {
  const int64_t rows = vectors.size(0);
  const int64_t width = vectors.size(1) * 2;
  if (!rotate_mat.defined()) return vectors.reshape({rows, width});
  return RotateVectors(vectors, rotate_mat.unsqueeze(1)).view({rows, width});
}

}  // namespace hivt::model
