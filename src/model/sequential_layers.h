// Layers of a torch::nn::Sequential applied one at a time, where a module runs its Sequential
// (kept for the official parameter names) itself: to fuse a LayerNorm with the ReLU after it, or
// to read a Linear whose weights are also packed with others.
#pragma once

#include <cstddef>

#include <ATen/core/Tensor.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/linear.h>

namespace hivt::model {

// Layer `index` of `sequential`, which must be a Linear.
const torch::nn::LinearImpl& LinearAt(const torch::nn::Sequential& sequential, size_t index);

// The Linear at `index` of `sequential` applied to x (through DirectLinear,
// model/batched_matmul.h).
at::Tensor ApplyLinear(const torch::nn::Sequential& sequential, size_t index, const at::Tensor& x);

// A FeedForward block (Linear, ReLU, Dropout, Linear, Dropout; model/local_encoder.h) applied to
// x: its own forward in training, where the dropouts act; otherwise the two Linears and the ReLU.
at::Tensor ApplyFeedForward(const torch::nn::Sequential& feed_forward, const at::Tensor& x);

// The LayerNorm at `index` of `sequential` applied to x through ApplyNorm (model/row_ops.h),
// ReLU after it when `relu`.
at::Tensor ApplyNormAt(const torch::nn::Sequential& sequential, size_t index, const at::Tensor& x,
                       bool relu);

}  // namespace hivt::model
