// The multimodal decoder (models/decoder.py, MLPDecoder): per mode, the Laplace location and
// scale of every future step and the mode logit.
#pragma once

#include <cstdint>
#include <utility>

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include "model/hivt_options.h"

namespace hivt::model {

class MLPDecoderImpl : public torch::nn::Module {
 public:
  explicit MLPDecoderImpl(const HivtOptions& options);

  // local_embed [N, D], global_embed [F, N, D] -> y_hat [F, N, H, 4] (location, scale), pi [N, F].
  std::pair<at::Tensor, at::Tensor> forward(const at::Tensor& local_embed,
                                            const at::Tensor& global_embed);
  void Pack();

 private:
  HivtOptions options_;
  torch::nn::Sequential aggr_embed_;  // Linear(2D, D), LayerNorm, ReLU over (global, local)
  torch::nn::Sequential loc_;         // Linear, LayerNorm, ReLU, Linear(D, 2H)
  torch::nn::Sequential scale_;       // same layout as loc
  torch::nn::Sequential pi_;          // over (local, global): ... Linear(D, 1)

  // The first layers of pi and aggr_embed read the same two inputs in opposite orders; split
  // by input, the local halves run once per agent instead of once per mode.
  at::Tensor global_weight_;  // [2D, D]: pi's and aggr_embed's columns for global_embed
  at::Tensor local_weight_;   // [2D, D]: their columns for local_embed
  at::Tensor first_bias_;     // [2D]
  // loc and scale share their input: their first layers as one matmul.
  at::Tensor head_weight_;  // [2D, D]
  at::Tensor head_bias_;    // [2D]
};
TORCH_MODULE(MLPDecoder);

}  // namespace hivt::model
