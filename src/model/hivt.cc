#include "model/hivt.h"

#include <ATen/ATen.h>

#include "model/graph_ops.h"

namespace hivt::model {

HiVTImpl::HiVTImpl(const HivtOptions& options)
    : options_(options),
      local_encoder_(register_module("local_encoder", LocalEncoder(options))),
      global_interactor_(register_module("global_interactor", GlobalInteractor(options))),
      decoder_(register_module("decoder", MLPDecoder(options))) {}

void HiVTImpl::Pack() {
  local_encoder_->Pack();
  global_interactor_->Pack();
  decoder_->Pack();
}

std::pair<at::Tensor, at::Tensor> HiVTImpl::forward(const HivtInput& input,
                                                    TensorDict* intermediates) {
  at::Tensor rotate_mat;  // [N, 2, 2] [[cos, -sin], [sin, cos]]; rows are rotated as v @ R
  if (options_.rotate) {
    rotate_mat = RotationMatrices(input.rotate_angles);
    if (intermediates != nullptr) intermediates->emplace_back("rotate_mat", rotate_mat);
  }
  // In training the packed weights are rebuilt from the parameters on every forward, under
  // autograd, so that gradients reach the parameters and each step sees the updated values.
  if (is_training()) Pack();
  const at::Tensor local_embed = local_encoder_(input, rotate_mat, intermediates);
  const at::Tensor global_embed = global_interactor_(input, local_embed, rotate_mat, intermediates);
  return decoder_(local_embed, global_embed);
}

}  // namespace hivt::model
