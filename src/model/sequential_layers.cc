#include "model/sequential_layers.h"

#include <ATen/ATen.h>
#include <torch/nn/modules/normalization.h>

#include "model/batched_matmul.h"
#include "model/row_ops.h"

namespace hivt::model {

const torch::nn::LinearImpl& LinearAt(const torch::nn::Sequential& sequential, size_t index) {
  return sequential->at<torch::nn::LinearImpl>(index);
}

at::Tensor ApplyLinear(const torch::nn::Sequential& sequential, size_t index, const at::Tensor& x) {
  const torch::nn::LinearImpl& linear = LinearAt(sequential, index);
  return DirectLinear(x, linear.weight, linear.bias);
}

at::Tensor ApplyFeedForward(const torch::nn::Sequential& feed_forward, const at::Tensor& x) {
  if (feed_forward->is_training()) return feed_forward.ptr()->forward(x);
  return ApplyLinear(feed_forward, 3, ApplyLinear(feed_forward, 0, x).relu_());
}

at::Tensor ApplyNormAt(const torch::nn::Sequential& sequential, size_t index, const at::Tensor& x,
                       bool relu) {
  return ApplyNorm(sequential->at<torch::nn::LayerNormImpl>(index), x, relu);
}

}  // namespace hivt::model
