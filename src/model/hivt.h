// HiVT (models/hivt.py): local encoder, global interactor and decoder; state_dict names as the
// official model's ("local_encoder.…", "global_interactor.…", "decoder.…").
#pragma once

#include <utility>

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include "model/decoder.h"
#include "model/global_interactor.h"
#include "model/hivt_input.h"
#include "model/hivt_options.h"
#include "model/local_encoder.h"
#include "model/tensor_dict.h"

namespace hivt::model {

// The whole model. Call Pack() after the parameters change (loading, device moves); forward()
// then only reads them, so concurrent forwards are safe.
class HiVTImpl : public torch::nn::Module {
 public:
  explicit HiVTImpl(const HivtOptions& options);

  // Returns y_hat [F, N, H, 4] and pi [N, F]; records every intermediate of output.pt into
  // `intermediates` when it is not null. `input` must be on this module's device.
  std::pair<at::Tensor, at::Tensor> forward(const HivtInput& input, TensorDict* intermediates);
  void Pack();

 private:
  HivtOptions options_;
  LocalEncoder local_encoder_;
  GlobalInteractor global_interactor_;
  MLPDecoder decoder_;
};
TORCH_MODULE(HiVT);

}  // namespace hivt::model
