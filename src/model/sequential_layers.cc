#include "model/sequential_layers.h"

#include <ATen/ATen.h>
#include <torch/nn/modules/normalization.h>

#include "model/row_ops.h"

namespace hivt::model {

const torch::nn::LinearImpl& LinearAt(const torch::nn::Sequential& sequential, size_t index) {
  return sequential->at<torch::nn::LinearImpl>(index);
}

at::Tensor ApplyLinear(const torch::nn::Sequential& sequential, size_t index, const at::Tensor& x) {
  const torch::nn::LinearImpl& linear = LinearAt(sequential, index);
  return at::linear(x, linear.weight, linear.bias);
}

at::Tensor ApplyNormAt(const torch::nn::Sequential& sequential, size_t index, const at::Tensor& x,
                       bool relu) {
  return ApplyNorm(sequential->at<torch::nn::LayerNormImpl>(index), x, relu);
}

}  // namespace hivt::model
