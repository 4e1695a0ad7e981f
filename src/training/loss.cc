#include "training/loss.h"

#include <ATen/ATen.h>

#include "model/graph_ops.h"

namespace hivt::training {
namespace {

constexpr double kMinScale = 1e-6;

}  // namespace

LossTerms HivtLoss(const at::Tensor& y_hat, const at::Tensor& pi, const at::Tensor& target,
                   const at::Tensor& valid, LocationLoss location_loss) {
  const int64_t num_nodes = y_hat.size(1);
  const at::Tensor valid_float = valid.to(y_hat.scalar_type());
  const at::Tensor location = y_hat.narrow(-1, 0, 2);
  // [F, N]: distance to the target summed over valid steps.
  const at::Tensor distance = ((location - target.unsqueeze(0)).norm(2, -1) * valid_float).sum(-1);
  const at::Tensor best_mode = distance.argmin(0);
  const at::Tensor best = y_hat.index({best_mode, at::arange(num_nodes, best_mode.options())});

  LossTerms terms;
  const at::Tensor valid_steps = valid.sum(-1);
  const at::Tensor target_nodes = valid_steps > 0;
  terms.num_target_nodes = target_nodes.sum().item<int64_t>();
  if (terms.num_target_nodes == 0) {
    terms.regression = y_hat.sum() * 0.0;
    terms.classification = pi.sum() * 0.0;
    terms.total = terms.regression + terms.classification;
    return terms;
  }

  const at::Tensor best_valid = best.index({valid});  // [V, 4]
  const at::Tensor target_valid = target.index({valid});
  const at::Tensor best_location = best_valid.narrow(-1, 0, 2);
  const at::Tensor raw_scale = best_valid.narrow(-1, 2, 2);
  const at::Tensor scale = raw_scale + (raw_scale.clamp_min(kMinScale) - raw_scale).detach();
  const at::Tensor error = (target_valid - best_location).abs();
  if (location_loss == LocationLoss::kL1) {
    terms.regression = ((2.0 * scale).log() + error.detach() / scale).mean() + error.mean();
  } else {
    terms.regression = ((2.0 * scale).log() + error / scale).mean();
  }

  const at::Tensor soft_target =
      at::softmax(-distance.index({at::indexing::Slice(), target_nodes}) /
                      valid_steps.index({target_nodes}).to(distance.scalar_type()),
                  0)
          .t()
          .detach();
  terms.classification =
      (-soft_target * at::log_softmax(pi.index({target_nodes}), -1)).sum(-1).mean();
  terms.total = terms.regression + terms.classification;
  return terms;
}

at::Tensor TargetsInAgentFrames(const at::Tensor& y, const at::Tensor& rotate_angles) {
  return at::bmm(y, model::RotationMatrices(rotate_angles));
}

}  // namespace hivt::training
