// The local encoder (models/local_encoder.py): agent-agent attention per history step within
// local_radius (AAEncoder), the temporal transformer over each agent's steps (TemporalEncoder),
// and agent-lane attention within map_radius (ALEncoder).
#pragma once

#include <cstdint>
#include <vector>

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include "model/embedding.h"
#include "model/hivt_input.h"
#include "model/hivt_options.h"
#include "model/step_graph.h"
#include "model/tensor_dict.h"

namespace hivt::model {

// Linear, ReLU, Dropout, Linear, Dropout as in the reference, so the weights are "mlp.0", "mlp.3";
// Dropout is the identity in eval mode.
torch::nn::Sequential FeedForward(int64_t embed_dim, double dropout);

// Agent-agent attention at every history step: each agent attends to the agents observed with it
// at that step within local_radius. All steps run as one graph, in passes of whole steps.
class AAEncoderImpl : public torch::nn::Module {
 public:
  explicit AAEncoderImpl(const HivtOptions& options);

  // x [N, T, 2] displacements, bos_mask [N, T], rotate_mat [N, 2, 2] or undefined, agent_type
  // [N] (read with class input), all of every agent; `graph` holds the edges into `targets`.
  // Returns [T, n, D] for every step of the n agents of `targets`.
  at::Tensor forward(const at::Tensor& x, const StepGraph& graph, const AgentRange& targets,
                     const at::Tensor& bos_mask, const at::Tensor& rotate_mat,
                     const at::Tensor& agent_type);
  void Pack();

 private:
  HivtOptions options_;
  SingleInputEmbedding center_embed_;
  MultipleInputEmbedding nbr_embed_;
  torch::nn::Linear lin_q_, lin_k_, lin_v_, lin_self_, lin_ih_, lin_hh_, out_proj_;
  torch::nn::LayerNorm norm1_, norm2_;
  torch::nn::Sequential mlp_;
  at::Tensor bos_token_;                      // [T, D]
  torch::nn::Embedding type_embed_{nullptr};  // [num_classes, D], class input only

  at::Tensor node_weight_, node_bias_;  // lin_q, lin_hh, lin_self stacked: [3D, D]
  at::Tensor edge_weight_, edge_bias_;  // lin_k, lin_v stacked: [2D, D]
};
TORCH_MODULE(AAEncoder);

// nn.MultiheadAttention's parameters ("in_proj_weight" rows q, k, v; "in_proj_bias";
// "out_proj") and its computation for self-attention with an additive mask, time-major.
class SelfAttentionImpl : public torch::nn::Module {
 public:
  SelfAttentionImpl(int64_t embed_dim, int64_t num_heads, double dropout);

  // x [L, N, D], mask [L, L] added to the scores. With last_row_only, only the attention of
  // row L-1 is computed and [1, N, D] returned.
  at::Tensor forward(const at::Tensor& x, const at::Tensor& mask, bool last_row_only);

  // Rebuilds the key/value projection from in_proj; call after loading the parameters.
  void Pack();

 private:
  int64_t embed_dim_;
  int64_t num_heads_;
  double dropout_;             // on the attention weights, training only
  at::Tensor in_proj_weight_;  // [3D, D]
  at::Tensor in_proj_bias_;    // [3D]
  torch::nn::Linear out_proj_;
  // in_proj's key and value rows reordered head by head, [H, (key, value), D/H] x D: every
  // (agent, head) key or value matrix is then a strided view of the one projection's output.
  at::Tensor key_value_weight_;
  at::Tensor key_value_bias_;
};
TORCH_MODULE(SelfAttention);

// Pre-norm transformer layer: x + SA(norm1(x)), then + FF(norm2(.)); in training, dropout on the
// attention weights, after SA, inside FF and after it, as nn.TransformerEncoderLayer.
class TemporalEncoderLayerImpl : public torch::nn::Module {
 public:
  TemporalEncoderLayerImpl(int64_t embed_dim, int64_t num_heads, double dropout);

  // x [L, N, D]; with last_row_only returns only row L-1, [1, N, D].
  at::Tensor forward(const at::Tensor& x, const at::Tensor& mask, bool last_row_only);

  void Pack() { self_attn_->Pack(); }

 private:
  double dropout_;
  SelfAttention self_attn_;
  torch::nn::Linear linear1_, linear2_;
  torch::nn::LayerNorm norm1_, norm2_;
};
TORCH_MODULE(TemporalEncoderLayer);

// Causal transformer over each agent's T steps plus a summary token; unobserved steps are
// replaced by a learned padding token. Returns the summary token's final state [N, D].
class TemporalEncoderImpl : public torch::nn::Module {
 public:
  explicit TemporalEncoderImpl(const HivtOptions& options);

  // x [T, N, D], padding_mask [N, T]. Records temporal_in, temporal_layers and temporal_embed
  // into `intermediates` when given; without it the last layer computes only the summary row.
  at::Tensor forward(const at::Tensor& x, const at::Tensor& padding_mask,
                     TensorDict* intermediates);

  // Rebuilds every layer's packed projections; call after loading the parameters.
  void Pack();

 private:
  torch::nn::ModuleList layers_;
  std::vector<TemporalEncoderLayer> layer_list_;
  torch::nn::LayerNorm norm_;
  at::Tensor padding_token_;  // [T, 1, D]
  at::Tensor cls_token_;      // [1, 1, D]
  at::Tensor pos_embed_;      // [T+1, 1, D]
  at::Tensor attn_mask_;      // buffer [T+1, T+1]: 0 at and below the diagonal, -inf above
};
TORCH_MODULE(TemporalEncoder);

// Agent-lane attention: each agent attends to the lane segments paired with it.
class ALEncoderImpl : public torch::nn::Module {
 public:
  explicit ALEncoderImpl(const HivtOptions& options);

  // x_actor [N, D]; edge_index [2, E] (row 0 lane, row 1 agent), edge_attr [E, 2] already
  // filtered by map_radius. Returns [N, D].
  at::Tensor forward(const at::Tensor& x_actor, const HivtInput& input,
                     const at::Tensor& edge_index, const at::Tensor& edge_attr,
                     const at::Tensor& rotate_mat);
  void Pack();

 private:
  HivtOptions options_;
  MultipleInputEmbedding lane_embed_;
  torch::nn::Linear lin_q_, lin_k_, lin_v_, lin_self_, lin_ih_, lin_hh_, out_proj_;
  torch::nn::LayerNorm norm1_, norm2_;
  torch::nn::Sequential mlp_;
  at::Tensor is_intersection_embed_;  // [2, D]
  at::Tensor turn_direction_embed_;   // [3, D]
  at::Tensor traffic_control_embed_;  // [2, D]

  at::Tensor node_weight_, node_bias_;  // lin_q, lin_hh, lin_self stacked: [3D, D]
  at::Tensor edge_weight_, edge_bias_;  // lin_k, lin_v stacked: [2D, D]
  at::Tensor category_table_;           // [2*3*2, D]: the three categorical embeddings summed
};
TORCH_MODULE(ALEncoder);

class LocalEncoderImpl : public torch::nn::Module {
 public:
  explicit LocalEncoderImpl(const HivtOptions& options);

  // Returns local_embed [N, D]; records the local intermediates when `intermediates` is given
  // (then in one pass, so that edge lists come out in the reference's order).
  at::Tensor forward(const HivtInput& input, const at::Tensor& rotate_mat,
                     TensorDict* intermediates);
  void Pack();

 private:
  // local_embed [n, D] of the agents of one range; `lane_pairs_in_radius` [E_al] marks the
  // lane pairs within map_radius.
  at::Tensor EncodeAgents(const HivtInput& input, const at::Tensor& rotate_mat,
                          const at::Tensor& lane_pairs_in_radius, const AgentRange& agents,
                          TensorDict* intermediates);

  HivtOptions options_;
  AAEncoder aa_encoder_;
  TemporalEncoder temporal_encoder_;
  ALEncoder al_encoder_;
};
TORCH_MODULE(LocalEncoder);

}  // namespace hivt::model
