#include "model/graph_ops.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <ATen/ATen.h>

#include "model/batched_matmul.h"
#include "model/simd.h"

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

// ATen's operations, for autograd, dropout and other devices or types.
void AttendWithAten(const at::Tensor& query, const at::Tensor& key, const at::Tensor& value,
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

// The fused inference path: float rows on the CPU, read in place.
struct EdgeRows {
  const float* queries;
  int64_t query_stride;
  const int64_t* query_index;
  const float* key;
  int64_t key_stride;
  const float* value;
  int64_t value_stride;
  const int64_t* target;
  float* aggregate;
  int64_t aggregate_stride;
  int64_t edges;
  int64_t heads;
  int64_t head_dim;
};

// scores[e, h] = q_h . k_h / sqrt(head_dim).
void ScoreScalar(const EdgeRows& rows, float scale, float* scores) {
  for (int64_t e = 0; e < rows.edges; ++e) {
    const float* q = rows.queries + rows.query_index[e] * rows.query_stride;
    const float* k = rows.key + e * rows.key_stride;
    for (int64_t h = 0; h < rows.heads; ++h) {
      float dot = 0.0f;
      for (int64_t j = h * rows.head_dim; j < (h + 1) * rows.head_dim; ++j) dot += q[j] * k[j];
      scores[e * rows.heads + h] = dot / scale;
    }
  }
}

// aggregate[target[e], head h] += weights[e, h] * v_h.
void AccumulateScalar(const EdgeRows& rows, const float* weights) {
  for (int64_t e = 0; e < rows.edges; ++e) {
    const float* v = rows.value + e * rows.value_stride;
    float* out = rows.aggregate + rows.target[e] * rows.aggregate_stride;
    for (int64_t h = 0; h < rows.heads; ++h) {
      const float weight = weights[e * rows.heads + h];
      for (int64_t j = h * rows.head_dim; j < (h + 1) * rows.head_dim; ++j) out[j] += v[j] * weight;
    }
  }
}

#if HIVT_HAS_AVX2_KERNELS
// Heads a multiple of 8 wide (HiVT-64 and HiVT-128 both) run 8 floats at a time (model/simd.h).
__attribute__((target("avx2,fma"))) void ScoreAvx2(const EdgeRows& rows, float scale,
                                                   float* scores) {
  for (int64_t e = 0; e < rows.edges; ++e) {
    const float* q = rows.queries + rows.query_index[e] * rows.query_stride;
    const float* k = rows.key + e * rows.key_stride;
    for (int64_t h = 0; h < rows.heads; ++h) {
      __m256 dot = _mm256_setzero_ps();
      for (int64_t j = h * rows.head_dim; j < (h + 1) * rows.head_dim; j += 8) {
        dot = _mm256_fmadd_ps(_mm256_loadu_ps(q + j), _mm256_loadu_ps(k + j), dot);
      }
      scores[e * rows.heads + h] = HorizontalSum(dot) / scale;
    }
  }
}

__attribute__((target("avx2,fma"))) void AccumulateAvx2(const EdgeRows& rows,
                                                        const float* weights) {
  for (int64_t e = 0; e < rows.edges; ++e) {
    const float* v = rows.value + e * rows.value_stride;
    float* out = rows.aggregate + rows.target[e] * rows.aggregate_stride;
    for (int64_t h = 0; h < rows.heads; ++h) {
      const __m256 weight = _mm256_set1_ps(weights[e * rows.heads + h]);
      for (int64_t j = h * rows.head_dim; j < (h + 1) * rows.head_dim; j += 8) {
        _mm256_storeu_ps(out + j,
                         _mm256_fmadd_ps(_mm256_loadu_ps(v + j), weight, _mm256_loadu_ps(out + j)));
      }
    }
  }
}
#else
void ScoreAvx2(const EdgeRows& rows, float scale, float* scores) {
  ScoreScalar(rows, scale, scores);
}
void AccumulateAvx2(const EdgeRows& rows, const float* weights) { AccumulateScalar(rows, weights); }
#endif

// One pass over the edges for the scores, the per-target softmax on [E, heads] only (ATen's
// vectorised exp), one pass adding the weighted values: the query rows are read where they lie
// instead of gathered, and no [E, D] product or message tensor is made.
void AttendFused(const EdgeRows& rows, int64_t num_targets) {
  const int64_t heads = rows.heads;
  const at::Tensor score_tensor = at::empty({rows.edges, heads}, at::kFloat);
  float* scores = score_tensor.data_ptr<float>();
  const bool avx2 = rows.head_dim % 8 == 0 && CpuHasAvx2();
  const float scale = std::sqrt(static_cast<float>(rows.head_dim));
  avx2 ? ScoreAvx2(rows, scale, scores) : ScoreScalar(rows, scale, scores);
  // The max per target only keeps exp in range; targets without edges never read theirs.
  std::vector<float> max(num_targets * heads, -std::numeric_limits<float>::infinity());
  for (int64_t e = 0; e < rows.edges; ++e) {
    float* target_max = max.data() + rows.target[e] * heads;
    for (int64_t h = 0; h < heads; ++h) {
      target_max[h] = std::max(target_max[h], scores[e * heads + h]);
    }
  }
  for (int64_t e = 0; e < rows.edges; ++e) {
    const float* target_max = max.data() + rows.target[e] * heads;
    for (int64_t h = 0; h < heads; ++h) scores[e * heads + h] -= target_max[h];
  }
  score_tensor.exp_();
  std::vector<float> sums(num_targets * heads, 0.0f);
  for (int64_t e = 0; e < rows.edges; ++e) {
    float* target_sum = sums.data() + rows.target[e] * heads;
    for (int64_t h = 0; h < heads; ++h) target_sum[h] += scores[e * heads + h];
  }
  for (float& sum : sums) sum += 1e-16f;
  for (int64_t e = 0; e < rows.edges; ++e) {
    const float* target_sum = sums.data() + rows.target[e] * heads;
    for (int64_t h = 0; h < heads; ++h) scores[e * heads + h] /= target_sum[h];
  }
  avx2 ? AccumulateAvx2(rows, scores) : AccumulateScalar(rows, scores);
}

bool RowsInPlace(const at::Tensor& rows) {
  return rows.dim() == 2 && rows.scalar_type() == at::kFloat && rows.device().is_cpu() &&
         (rows.stride(1) == 1 || rows.size(1) <= 1);
}

bool IndexInPlace(const at::Tensor& index) {
  return index.scalar_type() == at::kLong && index.device().is_cpu() && index.is_contiguous();
}

}  // namespace

void AttendOverEdges(const at::Tensor& queries, const at::Tensor& query_index,
                     const at::Tensor& key, const at::Tensor& value, const at::Tensor& target,
                     int64_t num_heads, double dropout, at::Tensor& aggregate) {
  const int64_t num_edges = query_index.size(0);
  if (num_edges == 0) return;
  const bool fused = !at::GradMode::is_enabled() && dropout == 0.0 && RowsInPlace(queries) &&
                     RowsInPlace(key) && RowsInPlace(value) && RowsInPlace(aggregate) &&
                     IndexInPlace(query_index) && IndexInPlace(target);
  if (!fused) {
    AttendWithAten(queries.index_select(0, query_index), key, value, target, num_heads, dropout,
                   aggregate);
    return;
  }
  const int64_t dim = queries.size(1);
  const EdgeRows rows{queries.data_ptr<float>(),
                      queries.stride(0),
                      query_index.data_ptr<int64_t>(),
                      key.data_ptr<float>(),
                      key.stride(0),
                      value.data_ptr<float>(),
                      value.stride(0),
                      target.data_ptr<int64_t>(),
                      aggregate.data_ptr<float>(),
                      aggregate.stride(0),
                      num_edges,
                      num_heads,
                      dim / num_heads};
  AttendFused(rows, aggregate.size(0));
}

at::Tensor DropoutIf(const at::Tensor& x, double p, bool training) {
  return training && p > 0.0 ? at::dropout(x, p, /*train=*/true) : x;
}

at::Tensor GatedUpdate(const at::Tensor& inputs, const at::Tensor& ih_weight,
                       const at::Tensor& ih_bias, const at::Tensor& hh, const at::Tensor& self) {
  const at::Tensor gate = DirectLinear(inputs, ih_weight, ih_bias).add_(hh).sigmoid_();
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
  const int64_t per_row = vectors.size(1);
  if (!rotate_mat.defined()) return vectors.reshape({rows, 2 * per_row});
  const bool fused = !at::GradMode::is_enabled() && vectors.device().is_cpu() &&
                     vectors.scalar_type() == at::kFloat && rotate_mat.scalar_type() == at::kFloat;
  if (!fused) return RotateVectors(vectors, rotate_mat.unsqueeze(1)).view({rows, 2 * per_row});
  // Per edge a 2x2 product per vector: ATen's broadcast multiply and sum over [M, K, 2, 2]
  // cost more than the products.
  const at::Tensor input = vectors.contiguous();
  const at::Tensor frames = rotate_mat.contiguous();
  TORCH_CHECK(input.dim() == 3 && input.size(2) == 2 && frames.numel() == 4 * rows,
              "RotateRows: vectors ", input.sizes(), " and frames ", frames.sizes(), " disagree");
  at::Tensor out = at::empty({rows, 2 * per_row}, input.options());
  const float* v = input.data_ptr<float>();
  const float* r = frames.data_ptr<float>();
  float* o = out.data_ptr<float>();
  for (int64_t m = 0; m < rows; ++m) {
    const float* frame = r + 4 * m;
    for (int64_t k = 0; k < per_row; ++k) {
      const float x = v[2 * (m * per_row + k)];
      const float y = v[2 * (m * per_row + k) + 1];
      o[2 * (m * per_row + k)] = x * frame[0] + y * frame[2];
      o[2 * (m * per_row + k) + 1] = x * frame[1] + y * frame[3];
    }
  }
  return out;
}

}  // namespace hivt::model
