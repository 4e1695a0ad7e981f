// HivtOutput: what one HiVT forward returns, for every agent of every scene in the batch.
#pragma once

#include <ATen/core/Tensor.h>

#include "model/tensor_dict.h"

namespace hivt::model {

struct HivtOutput {
  // [F, N, H, 4] float32: [..., 0:2] displacement from the agent's position at T-1 in its own
  // frame (scene frame times rotate_mat), [..., 2:4] the Laplace scale (> 0).
  at::Tensor y_hat;
  at::Tensor pi;  // [N, F] float32: mode logits (no softmax)
  // The reference's intermediates under output.pt's names (aa_embed, temporal_embed, ...);
  // filled only by HivtModel::ForwardWithIntermediates.
  TensorDict intermediates;
};

}  // namespace hivt::model
