#include "model/decoder.h"

#include <ATen/ATen.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>

#include "model/batched_matmul.h"
#include "model/sequential_layers.h"

namespace hivt::model {
namespace {

using torch::nn::LayerNorm;
using torch::nn::LayerNormOptions;
using torch::nn::Linear;
using torch::nn::ReLU;

constexpr double kMinScale = 1e-3;  // MLPDecoder's min_scale

LayerNorm Norm(int64_t dim) { return LayerNorm(LayerNormOptions({dim})); }

}  // namespace

MLPDecoderImpl::MLPDecoderImpl(const HivtOptions& options) : options_(options) {
  const int64_t dim = options.embed_dim;
  const int64_t out = 2 * options.future_steps;
  aggr_embed_ =
      register_module("aggr_embed", torch::nn::Sequential(Linear(2 * dim, dim), Norm(dim), ReLU()));
  loc_ = register_module(
      "loc", torch::nn::Sequential(Linear(dim, dim), Norm(dim), ReLU(), Linear(dim, out)));
  scale_ = register_module(
      "scale", torch::nn::Sequential(Linear(dim, dim), Norm(dim), ReLU(), Linear(dim, out)));
  pi_ = register_module(
      "pi", torch::nn::Sequential(Linear(2 * dim, dim), Norm(dim), ReLU(), Linear(dim, dim),
                                  Norm(dim), ReLU(), Linear(dim, 1)));
}

void MLPDecoderImpl::Pack() {
  const int64_t dim = options_.embed_dim;
  const at::Tensor& pi_weight = LinearAt(pi_, 0).weight;            // [D, (local, global)]
  const at::Tensor& aggr_weight = LinearAt(aggr_embed_, 0).weight;  // [D, (global, local)]
  global_weight_ = at::cat({pi_weight.narrow(1, dim, dim), aggr_weight.narrow(1, 0, dim)});
  local_weight_ = at::cat({pi_weight.narrow(1, 0, dim), aggr_weight.narrow(1, dim, dim)});
  first_bias_ = at::cat({LinearAt(pi_, 0).bias, LinearAt(aggr_embed_, 0).bias});
  head_weight_ = at::cat({LinearAt(loc_, 0).weight, LinearAt(scale_, 0).weight});
  head_bias_ = at::cat({LinearAt(loc_, 0).bias, LinearAt(scale_, 0).bias});
}

std::pair<at::Tensor, at::Tensor> MLPDecoderImpl::forward(const at::Tensor& local_embed,
                                                          const at::Tensor& global_embed) {
  const int64_t dim = options_.embed_dim;
  const int64_t modes = options_.num_modes;
  const int64_t num_agents = local_embed.size(0);
  const int64_t steps = options_.future_steps;
  // [F, N, 2D]: pi's first layer | aggr_embed's first layer.
  const at::Tensor first = at::matmul(global_embed, global_weight_.t()) +
                           DirectLinear(local_embed, local_weight_, first_bias_);
  at::Tensor pi = ApplyNormAt(pi_, 1, first.narrow(-1, 0, dim), /*relu=*/true);
  pi = ApplyNormAt(pi_, 4, ApplyLinear(pi_, 3, pi), /*relu=*/true);
  pi = ApplyLinear(pi_, 6, pi).squeeze(-1).t();  // [N, F]
  const at::Tensor out = ApplyNormAt(aggr_embed_, 1, first.narrow(-1, dim, dim), /*relu=*/true);

  const at::Tensor head = DirectLinear(out, head_weight_, head_bias_);  // loc | scale
  const at::Tensor loc =
      ApplyLinear(loc_, 3, ApplyNormAt(loc_, 1, head.narrow(-1, 0, dim), /*relu=*/true));
  at::Tensor scale =
      ApplyLinear(scale_, 3, ApplyNormAt(scale_, 1, head.narrow(-1, dim, dim), /*relu=*/true));
  // elu + 1, then + min_scale, in the reference's order.
  scale = at::elu(scale).view({modes, num_agents, steps, 2}).add(1.0).add(kMinScale);
  const at::Tensor y_hat = at::cat({loc.view({modes, num_agents, steps, 2}), scale}, -1);
  return {y_hat, pi};
}

}  // namespace hivt::model
