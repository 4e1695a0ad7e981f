#include "model/graph_ops.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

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

namespace {

// AttendOverEdges on the tensor ops: the fallback for other dtypes and devices.
void AttendOverEdgesTensorOps(const at::Tensor& query, const at::Tensor& key,
                              const at::Tensor& value, const at::Tensor& target, int64_t num_heads,
                              at::Tensor& aggregate) {
  const int64_t num_edges = query.size(0);
  const int64_t dim = query.size(1);
  const int64_t head_dim = dim / num_heads;
  const int64_t num_targets = aggregate.size(0);
  at::Tensor scores = at::mul(query, key).view({num_edges, num_heads, head_dim}).sum(-1);
  scores.div_(std::sqrt(static_cast<double>(head_dim)));
  // Softmax per target and head; the max is only for stability and never read for targets
  // without edges.
  const at::Tensor head_index = target.unsqueeze(1).expand({num_edges, num_heads});
  const at::Tensor max = at::zeros({num_targets, num_heads}, scores.options())
                             .scatter_reduce_(0, head_index, scores, "amax",
                                              /*include_self=*/false);
  at::Tensor weights = scores.sub_(max.index_select(0, target)).exp_();
  at::Tensor sums = at::zeros({num_targets, num_heads}, scores.options());
  sums.index_add_(0, target, weights).add_(1e-16);
  weights.div_(sums.index_select(0, target));
  const at::Tensor messages =
      at::mul(value.view({num_edges, num_heads, head_dim}), weights.unsqueeze(-1));
  aggregate.index_add_(0, target, messages.view({num_edges, dim}));
}

// Rows of a 2-D float CPU tensor with unit column stride (a row narrow of a contiguous matrix
// qualifies), else a contiguous copy.
at::Tensor RowMajor(const at::Tensor& tensor) {
  return tensor.stride(1) == 1 ? tensor : tensor.contiguous();
}

}  // namespace

void AttendOverEdges(const at::Tensor& query, const at::Tensor& key, const at::Tensor& value,
                     const at::Tensor& target, int64_t num_heads, at::Tensor& aggregate) {
  const int64_t num_edges = query.size(0);
  if (num_edges == 0) return;
  const bool fused = query.device().is_cpu() && query.scalar_type() == at::kFloat &&
                     key.scalar_type() == at::kFloat && value.scalar_type() == at::kFloat &&
                     aggregate.scalar_type() == at::kFloat && aggregate.device().is_cpu() &&
                     aggregate.stride(1) == 1 && target.scalar_type() == at::kLong;
  if (!fused) {
    AttendOverEdgesTensorOps(query, key, value, target, num_heads, aggregate);
    return;
  }
  // One pass over the edges per softmax stage, with no [E, D] temporaries: the same operations
  // in the same order as the tensor-op version (scores, per-target max, exp, sums + 1e-16,
  // weights, messages added in edge order).
  const int64_t dim = query.size(1);
  const int64_t head_dim = dim / num_heads;
  const int64_t num_targets = aggregate.size(0);
  const at::Tensor q = RowMajor(query);
  const at::Tensor k = RowMajor(key);
  const at::Tensor v = RowMajor(value);
  const at::Tensor t = target.contiguous();
  const float* q_data = q.data_ptr<float>();
  const float* k_data = k.data_ptr<float>();
  const float* v_data = v.data_ptr<float>();
  const int64_t* t_data = t.data_ptr<int64_t>();
  float* out = aggregate.data_ptr<float>();
  const int64_t q_stride = q.stride(0);
  const int64_t k_stride = k.stride(0);
  const int64_t v_stride = v.stride(0);
  const int64_t out_stride = aggregate.stride(0);
  const float norm = static_cast<float>(std::sqrt(static_cast<double>(head_dim)));

  std::vector<float> scores(static_cast<size_t>(num_edges * num_heads));
  std::vector<float> max(static_cast<size_t>(num_targets * num_heads),
                         -std::numeric_limits<float>::infinity());
  for (int64_t e = 0; e < num_edges; ++e) {
    const int64_t node = t_data[e];
    TORCH_CHECK(node >= 0 && node < num_targets, "AttendOverEdges: target ", node,
                " out of range [0, ", num_targets, ")");
    const float* qe = q_data + e * q_stride;
    const float* ke = k_data + e * k_stride;
    for (int64_t h = 0; h < num_heads; ++h) {
      float dot = 0.0f;
      for (int64_t j = h * head_dim; j < (h + 1) * head_dim; ++j) dot += qe[j] * ke[j];
      const float score = dot / norm;
      scores[e * num_heads + h] = score;
      float& m = max[node * num_heads + h];
      m = std::max(m, score);
    }
  }
  std::vector<float> sums(static_cast<size_t>(num_targets * num_heads), 0.0f);
  for (int64_t e = 0; e < num_edges; ++e) {
    const int64_t node = t_data[e];
    for (int64_t h = 0; h < num_heads; ++h) {
      float& w = scores[e * num_heads + h];
      w = std::exp(w - max[node * num_heads + h]);
      sums[node * num_heads + h] += w;
    }
  }
  for (float& sum : sums) sum += 1e-16f;
  for (int64_t e = 0; e < num_edges; ++e) {
    const int64_t node = t_data[e];
    const float* ve = v_data + e * v_stride;
    float* row = out + node * out_stride;
    for (int64_t h = 0; h < num_heads; ++h) {
      const float w = scores[e * num_heads + h] / sums[node * num_heads + h];
      for (int64_t j = h * head_dim; j < (h + 1) * head_dim; ++j) row[j] += ve[j] * w;
    }
  }
}

at::Tensor GatedUpdate(const at::Tensor& inputs, const at::Tensor& ih_weight,
                       const at::Tensor& ih_bias, const at::Tensor& hh, const at::Tensor& self) {
  const at::Tensor gate = at::linear(inputs, ih_weight, ih_bias).add_(hh).sigmoid_();
  return at::addcmul(inputs, gate, at::sub(self, inputs));
}

at::Tensor RotateRows(const at::Tensor& vectors, const at::Tensor& rotate_mat) {
  const int64_t rows = vectors.size(0);
  const int64_t width = vectors.size(1) * 2;
  if (!rotate_mat.defined()) return vectors.reshape({rows, width});
  return at::bmm(vectors, rotate_mat).view({rows, width});
}

}  // namespace hivt::model
