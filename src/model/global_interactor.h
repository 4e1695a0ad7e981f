// The global interactor (models/global_interactor.py): attention between all agents observed
// now, over their relative pose, then one embedding per mode.
#pragma once

#include <cstdint>
#include <vector>

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include "model/embedding.h"
#include "model/hivt_input.h"
#include "model/hivt_options.h"
#include "model/tensor_dict.h"

namespace hivt::model {

// One round of agent-agent attention whose keys and values add node and edge projections.
class GlobalInteractorLayerImpl : public torch::nn::Module {
 public:
  GlobalInteractorLayerImpl(int64_t embed_dim, int64_t num_heads, double dropout,
                            int64_t max_edges_per_pass);

  // x [N, D]; edge_index [2, E]; edge_attr [E, D] the relative embeddings.
  at::Tensor forward(const at::Tensor& x, const at::Tensor& edge_index,
                     const at::Tensor& edge_attr);
  void Pack();

 private:
  int64_t embed_dim_;
  int64_t num_heads_;
  double dropout_;
  int64_t max_edges_per_pass_;
  torch::nn::Linear lin_q_node_, lin_k_node_, lin_k_edge_, lin_v_node_, lin_v_edge_, lin_self_,
      lin_ih_, lin_hh_, out_proj_;
  torch::nn::LayerNorm norm1_, norm2_;
  torch::nn::Sequential mlp_;

  at::Tensor node_weight_, node_bias_;  // lin_q_node, lin_k_node, lin_v_node, lin_hh, lin_self
  at::Tensor edge_weight_, edge_bias_;  // lin_k_edge, lin_v_edge
};
TORCH_MODULE(GlobalInteractorLayer);

class GlobalInteractorImpl : public torch::nn::Module {
 public:
  explicit GlobalInteractorImpl(const HivtOptions& options);

  // local_embed [N, D] -> global_embed [F, N, D]; records the global intermediates when given.
  at::Tensor forward(const HivtInput& input, const at::Tensor& local_embed,
                     const at::Tensor& rotate_mat, TensorDict* intermediates);
  void Pack();

 private:
  HivtOptions options_;
  // MultipleInputEmbedding (relative position, relative heading) with rotation, otherwise a
  // SingleInputEmbedding of the relative position, as in the reference.
  MultipleInputEmbedding rel_embed_multiple_{nullptr};
  SingleInputEmbedding rel_embed_single_{nullptr};
  torch::nn::ModuleList global_interactor_layers_;
  std::vector<GlobalInteractorLayer> layers_;
  torch::nn::LayerNorm norm_;
  torch::nn::Linear multihead_proj_;
};
TORCH_MODULE(GlobalInteractor);

}  // namespace hivt::model
