// HivtModel: a HiVT loaded from official-format weights, turning HivtInput into HivtOutput on
// the configured device. The public face of hivt::model; libtorch modules stay behind it.
#pragma once

#include <filesystem>
#include <memory>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include "model/hivt_input.h"
#include "model/hivt_options.h"
#include "model/hivt_output.h"
#include "model/tensor_dict.h"

namespace hivt::model {

// Immutable once created; Forward() may run on several threads at once (it only reads the
// weights). Inputs may be on any device; outputs are on the CPU.
class HivtModel {
 public:
  // Validates `options`, builds the model, loads `weights_path` (a torch.save'd dict of the
  // official state_dict), and sets the intra-op thread count. Any missing, unexpected or
  // mis-shaped weight fails with every offender named.
  static absl::StatusOr<std::unique_ptr<HivtModel>> Create(
      const HivtOptions& options, const std::filesystem::path& weights_path);
  static absl::StatusOr<std::unique_ptr<HivtModel>> Create(const HivtOptions& options,
                                                           const TensorDict& state_dict);
  ~HivtModel();
  HivtModel(const HivtModel&) = delete;
  HivtModel& operator=(const HivtModel&) = delete;

  // INVALID_ARGUMENT naming the field when the input does not match the options.
  absl::StatusOr<HivtOutput> Forward(const HivtInput& input) const;
  // Forward() plus the reference's intermediates (for parity checks; slower).
  absl::StatusOr<HivtOutput> ForwardWithIntermediates(const HivtInput& input) const;

  const HivtOptions& Options() const { return options_; }

 private:
  struct Impl;
  HivtModel(const HivtOptions& options, std::unique_ptr<Impl> impl);
  absl::StatusOr<HivtOutput> Run(const HivtInput& input, bool with_intermediates) const;

  HivtOptions options_;
  std::unique_ptr<Impl> impl_;
};

// Checks shapes, dtypes and index ranges of `input` against `options`.
absl::Status ValidateInput(const HivtInput& input, const HivtOptions& options);

}  // namespace hivt::model
