// SingleInputEmbedding and MultipleInputEmbedding (models/embedding.py): the MLPs that embed
// continuous (and categorical) inputs into embed_dim.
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

namespace hivt::model {

// Linear, LayerNorm, ReLU, Linear, LayerNorm, ReLU, Linear, LayerNorm as "embed.0" ... "embed.7".
// Thread-compatible, like every module here: forward() only reads parameters.
class SingleInputEmbeddingImpl : public torch::nn::Module {
 public:
  SingleInputEmbeddingImpl(int64_t in_channel, int64_t out_channel);
  at::Tensor forward(const at::Tensor& x);

 private:
  torch::nn::Sequential embed_;
};
TORCH_MODULE(SingleInputEmbedding);

// One Linear-LayerNorm-ReLU-Linear branch per continuous input ("module_list.<k>"), the branch
// outputs and categorical embeddings summed, then LayerNorm-ReLU-Linear-LayerNorm ("aggr_embed").
// Every caller has all inputs for the same rows, so after Pack() the branches run together: one
// block-diagonal matmul, one LayerNorm, one matmul over the concatenated hidden states.
class MultipleInputEmbeddingImpl : public torch::nn::Module {
 public:
  MultipleInputEmbeddingImpl(std::vector<int64_t> in_channels, int64_t out_channel);

  // inputs [M, sum(in_channels)]: the continuous inputs side by side, in module_list order.
  // categorical [M, D]: the sum of the categorical embeddings of each row, or undefined.
  at::Tensor forward(const at::Tensor& inputs, const at::Tensor& categorical = {});

  // Rebuilds the fused weights from the parameters; call after loading them.
  void Pack();

 private:
  struct Branch {
    torch::nn::Linear in{nullptr};
    torch::nn::LayerNorm norm{nullptr};
    torch::nn::Linear out{nullptr};
  };

  std::vector<int64_t> in_channels_;
  int64_t out_channel_;
  std::vector<Branch> branches_;
  torch::nn::ModuleList module_list_;
  torch::nn::Sequential aggr_embed_;

  at::Tensor in_weight_;    // [K*D, sum(in)] block-diagonal
  at::Tensor in_bias_;      // [K*D]
  at::Tensor norm_weight_;  // [K, D]
  at::Tensor norm_bias_;    // [K, D]
  at::Tensor out_weight_;   // [D, K*D]
  at::Tensor out_bias_;     // [D]: the branch biases summed
};
TORCH_MODULE(MultipleInputEmbedding);

}  // namespace hivt::model
