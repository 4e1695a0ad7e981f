// Per-row kernels fused for inference on CPU floats, with ATen's operations for everything else
// (autograd, other devices and types). LayerNorm as every HiVT norm uses it (nn.LayerNorm over
// the last dimension, eps 1e-5) with its affine and an optional ReLU in one pass per row: ATen
// runs that as three or four operations with their own outputs, and the per-branch affine of the
// embeddings (a broadcast addcmul) alone cost more than the norm. Softmax over short rows (the
// temporal attention's 21 or 51 steps), where ATen's kernel vectorises along the row.
#pragma once

#include <cstdint>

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

// scores = softmax(scores, -1). In inference on a contiguous CPU float tensor the values are
// overwritten in place (-inf entries, as masks give, become 0); otherwise `scores` is replaced by
// ATen's softmax, which autograd can differentiate.
void SoftmaxRowsInPlace(at::Tensor& scores);

// Whether the rows of `x` (every dimension but the last merged) lie one stride apart with unit
// stride along each row, as a narrow of the last dimension leaves them; sets `row_stride` then.
bool UniformRows(const at::Tensor& x, int64_t* row_stride);

}  // namespace hivt::model
