// HiVT's training loss (the official training_step; docs/spec/preprocessing.md 11): per node, the
// mode whose locations are closest to the target summed over the valid steps is the best mode; the
// loss is the Laplace negative log-likelihood of that mode on the valid steps plus the
// cross-entropy of the mode logits against softmax(-distance per valid step) over the modes.
#pragma once

#include <ATen/core/Tensor.h>

namespace hivt::training {

struct LossTerms {
  at::Tensor total;           // [] regression + classification
  at::Tensor regression;      // [] mean NLL over valid (step, coordinate) entries
  at::Tensor classification;  // [] mean over nodes with at least one valid step
  int64_t num_target_nodes = 0;
};

// What the best mode's locations learn from.
enum class LocationLoss {
  // The reference: the Laplace NLL, whose location gradient is sign(error) / scale. Nodes that
  // stand still get small scales and gradients a thousand times those of the moving ones.
  kLaplaceNll,
  // The L1 distance (same gradient for every node), the Laplace NLL with the error held fixed
  // training only the scales: locations reach metre-scale displacements in fewer steps, for
  // training on a small budget. The regression term adds the mean L1 distance to the NLL.
  kL1,
};

// y_hat [F, N, H, 4] (location, Laplace scale; agent frames), pi [N, F] logits, target [N, H, 2]
// in the same agent frames, valid [N, H] bool. Scales below 1e-6 count as 1e-6 in the NLL with
// the gradient passed through unchanged, as the reference's clamp under no_grad. With no valid
// step at all every term is a zero that still depends on y_hat and pi (backward works).
LossTerms HivtLoss(const at::Tensor& y_hat, const at::Tensor& pi, const at::Tensor& target,
                   const at::Tensor& valid, LocationLoss location_loss = LocationLoss::kLaplaceNll);

// The scene-frame future y [N, H, 2] (relative to each node's position now) in each node's agent
// frame: y @ R(angle) with R = [[cos, -sin], [sin, cos]], as the reference rotates data.y.
at::Tensor TargetsInAgentFrames(const at::Tensor& y, const at::Tensor& rotate_angles);

}  // namespace hivt::training
