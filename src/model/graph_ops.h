// Message-passing kernels shared by the HiVT attention layers. They give PyTorch Geometric's
// MessagePassing semantics (softmax over each target's incoming edges, scatter-add aggregation)
// on flat edge lists, vectorised over edges, in passes of bounded size.
#pragma once

#include <cstdint>
#include <vector>

#include <ATen/core/Tensor.h>

namespace hivt::model {

// A run of consecutive edge groups processed in one pass. Every target's edges lie in one group,
// so a pass sees all the edges of each target it touches and its softmax is complete.
struct EdgePass {
  int64_t first_group = 0;
  int64_t end_group = 0;  // exclusive
  int64_t first_edge = 0;
  int64_t end_edge = 0;  // exclusive
};

// Cuts groups 0..G-1 (group g owns edges [group_ends[g-1], group_ends[g])) into consecutive
// passes of at most `max_edges` edges; a larger group runs alone.
std::vector<EdgePass> PlanEdgePasses(const std::vector<int64_t>& group_ends, int64_t max_edges);

// Edges reordered (stably) so that each target's edges are consecutive, and the passes over
// them. `order` is undefined when all edges fit one pass and need no reordering.
struct TargetPlan {
  at::Tensor order;              // [E] int64 edge permutation, or undefined (identity)
  std::vector<EdgePass> passes;  // groups are target nodes
};
TargetPlan PlanByTarget(const at::Tensor& target, int64_t num_targets, int64_t max_edges);

// Multi-head attention of each target over its incoming edges, added into `aggregate`
// [num_targets, D]: scores q.k / sqrt(D / heads) per head, softmax over the edges sharing a
// target (torch_geometric.utils.softmax, including its 1e-16), values weighted and summed.
// Edge e's query is row query_index[e] of `queries` [Q, D]; `key`, `value` are [E, D];
// `target` [E] indexes rows of `aggregate`. `dropout` > 0 drops attention weights (training).
// In inference on CPU floats this is one fused pass that reads every row in place; otherwise
// ATen's operations, and with autograd on nothing the backward needs is overwritten.
void AttendOverEdges(const at::Tensor& queries, const at::Tensor& query_index,
                     const at::Tensor& key, const at::Tensor& value, const at::Tensor& target,
                     int64_t num_heads, double dropout, at::Tensor& aggregate);

// at::dropout with probability `p` when `training`, else the input itself.
at::Tensor DropoutIf(const at::Tensor& x, double p, bool training);

// The gated update shared by the HiVT attention layers: inputs + sigmoid(ih(inputs) + hh) *
// (self - inputs), where ih is lin_ih applied here and hh, self are the node projections.
at::Tensor GatedUpdate(const at::Tensor& inputs, const at::Tensor& ih_weight,
                       const at::Tensor& ih_bias, const at::Tensor& hh, const at::Tensor& self);

// [M, 2, 2] rotations [[cos, -sin], [sin, cos]] of `angles` [M]; row vectors rotate as v @ R.
at::Tensor RotationMatrices(const at::Tensor& angles);

// Row vectors [..., 2] times rotations [..., 2, 2] (broadcast), v @ R: the reference's matmul,
// elementwise, because a batched matmul of 1x2 by 2x2 products runs libtorch's small-matrix loop
// on the CPU (22 of the 26 bmm calls of a HiVT-64 batch-1 forward before).
at::Tensor RotateVectors(const at::Tensor& vectors, const at::Tensor& rotate_mat);

// Row vectors [M, K, 2] expressed in the frames rotate_mat [M, 2, 2] (v @ R, as the reference's
// bmm), flattened to [M, 2K]; without rotation the vectors are only flattened. One plain loop
// in inference on CPU floats, ATen's operations otherwise.
at::Tensor RotateRows(const at::Tensor& vectors, const at::Tensor& rotate_mat);

}  // namespace hivt::model
