// LayerNorm as every HiVT norm uses it (nn.LayerNorm over the last dimension, eps 1e-5), fused
// with its affine and an optional ReLU into one pass over each row in inference. ATen runs the
// same as three or four operations with their own allocations; the per-branch affine of the
// embeddings (a broadcast addcmul) alone cost more than the norm.
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/modules/normalization.h>

namespace hivt::model {

// LayerNorm(x) * weight + bias over the last dimension D of `x`, then ReLU when `relu`. `weight`
// and `bias` are [D], or [G, D] for x [..., G, D]: one affine per group. Returns a new
// contiguous tensor. Floats on the CPU without autograd take one fused pass per row (on the
// intra-op threads for large inputs); anything else runs ATen's layer_norm, so gradients flow.
at::Tensor NormalizeRows(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias,
                         bool relu = false);

// NormalizeRows with the parameters of `norm`.
at::Tensor ApplyNorm(const torch::nn::LayerNormImpl& norm, const at::Tensor& x, bool relu = false);

}  // namespace hivt::model
