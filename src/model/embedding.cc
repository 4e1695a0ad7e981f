#include "model/embedding.h"

#include <utility>

#include <ATen/ATen.h>
#include <torch/nn/modules/activation.h>

#include "model/batched_matmul.h"
#include "model/row_ops.h"
#include "model/sequential_layers.h"

namespace hivt::model {
namespace {

using torch::nn::LayerNorm;
using torch::nn::LayerNormOptions;
using torch::nn::Linear;
using torch::nn::ReLU;

}  // namespace

SingleInputEmbeddingImpl::SingleInputEmbeddingImpl(int64_t in_channel, int64_t out_channel)
    : embed_(register_module(
          "embed",
          torch::nn::Sequential(
              Linear(in_channel, out_channel), LayerNorm(LayerNormOptions({out_channel})), ReLU(),
              Linear(out_channel, out_channel), LayerNorm(LayerNormOptions({out_channel})), ReLU(),
              Linear(out_channel, out_channel), LayerNorm(LayerNormOptions({out_channel}))))) {}

at::Tensor SingleInputEmbeddingImpl::forward(const at::Tensor& x) {
  // Three (Linear, LayerNorm) stages, ReLU after the first two: each norm fused with its ReLU.
  at::Tensor hidden = x;
  for (size_t linear = 0; linear < embed_->size(); linear += 3) {
    hidden = ApplyNormAt(embed_, linear + 1, ApplyLinear(embed_, linear, hidden),
                         /*relu=*/linear + 3 < embed_->size());
  }
  return hidden;
}

MultipleInputEmbeddingImpl::MultipleInputEmbeddingImpl(std::vector<int64_t> in_channels,
                                                       int64_t out_channel)
    : in_channels_(std::move(in_channels)), out_channel_(out_channel) {
  module_list_ = register_module("module_list", torch::nn::ModuleList());
  for (int64_t in_channel : in_channels_) {
    Branch branch{Linear(in_channel, out_channel), LayerNorm(LayerNormOptions({out_channel})),
                  Linear(out_channel, out_channel)};
    module_list_->push_back(torch::nn::Sequential(branch.in, branch.norm, ReLU(), branch.out));
    branches_.push_back(std::move(branch));
  }
  aggr_embed_ = register_module(
      "aggr_embed", torch::nn::Sequential(LayerNorm(LayerNormOptions({out_channel})), ReLU(),
                                          Linear(out_channel, out_channel),
                                          LayerNorm(LayerNormOptions({out_channel}))));
}

void MultipleInputEmbeddingImpl::Pack() {
  const int64_t num_branches = static_cast<int64_t>(branches_.size());
  const at::Tensor like = branches_[0].in->weight;
  int64_t total_in = 0;
  for (int64_t in_channel : in_channels_) total_in += in_channel;
  in_weight_ = at::zeros({num_branches * out_channel_, total_in}, like.options());
  std::vector<at::Tensor> in_biases, norm_weights, norm_biases, out_weights;
  at::Tensor out_bias = at::zeros({out_channel_}, like.options());
  int64_t column = 0;
  for (int64_t k = 0; k < num_branches; ++k) {
    const Branch& branch = branches_[k];
    in_weight_.narrow(0, k * out_channel_, out_channel_)
        .narrow(1, column, in_channels_[k])
        .copy_(branch.in->weight);
    column += in_channels_[k];
    in_biases.push_back(branch.in->bias);
    norm_weights.push_back(branch.norm->weight);
    norm_biases.push_back(branch.norm->bias);
    out_weights.push_back(branch.out->weight);
    out_bias += branch.out->bias;
  }
  in_bias_ = at::cat(in_biases);
  norm_weight_ = at::stack(norm_weights);
  norm_bias_ = at::stack(norm_biases);
  out_weight_ = at::cat(out_weights, 1).contiguous();
  out_bias_ = out_bias;
}

at::Tensor MultipleInputEmbeddingImpl::forward(const at::Tensor& inputs,
                                               const at::Tensor& categorical) {
  const int64_t rows = inputs.size(0);
  const int64_t num_branches = static_cast<int64_t>(branches_.size());
  at::Tensor hidden =
      DirectLinear(inputs, in_weight_, in_bias_).view({rows, num_branches, out_channel_});
  hidden = NormalizeRows(hidden, norm_weight_, norm_bias_, /*relu=*/true);
  at::Tensor out =
      DirectLinear(hidden.view({rows, num_branches * out_channel_}), out_weight_, out_bias_);
  if (categorical.defined()) out.add_(categorical);
  // aggr_embed: LayerNorm, ReLU, Linear, LayerNorm.
  out = ApplyNormAt(aggr_embed_, 0, out, /*relu=*/true);
  return ApplyNormAt(aggr_embed_, 3, ApplyLinear(aggr_embed_, 2, out), /*relu=*/false);
}

}  // namespace hivt::model
