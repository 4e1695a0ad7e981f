// HivtModel: a HiVT loaded from official-format weights, turning HivtInput into HivtOutput on
// the configured device. The public face of hivt::model; libtorch modules stay behind it.
#pragma once

#include <filesystem>
#include <memory>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "model/hivt_input.h"
#include "model/hivt_options.h"
#include "model/hivt_output.h"
#include "model/tensor_dict.h"

namespace hivt::model {

// Immutable once created; the forwards may run on several threads at once (they only read the
// weights). Inputs may be on any device; outputs are on the CPU. Creating one changes no
// process-wide setting: mains apply those with ConfigureRuntime (model/runtime.h).
class HivtModel {
 public:
  // Validates `options`, builds the model and loads `weights_path` (a torch.save'd dict of the
  // official state_dict). Any missing, unexpected or mis-shaped weight fails with every offender
  // named.
  static absl::StatusOr<std::unique_ptr<HivtModel>> Create(
      const HivtOptions& options, const std::filesystem::path& weights_path);
  static absl::StatusOr<std::unique_ptr<HivtModel>> Create(const HivtOptions& options,
                                                           const TensorDict& state_dict);
  ~HivtModel();
  HivtModel(const HivtModel&) = delete;
  HivtModel& operator=(const HivtModel&) = delete;

  // One output per element of `scenes`, in order; each element is one scene's input as
  // PreprocessScene makes it (or scenes batched into one input, kept together). Scenes share no
  // edge, so each result is that scene's forward alone up to float summation order, and a scene
  // fails alone: INVALID_ARGUMENT naming the field when its input does not match the options,
  // INTERNAL "non-finite output" when its y_hat or pi holds NaN or infinity. On the CPU with
  // several intra-op threads, whole scenes run in up to at::get_num_threads() groups of about
  // equal agent counts, one forward per group on a thread of its own; a group whose forward
  // fails fails its scenes (INTERNAL naming the error).
  std::vector<absl::StatusOr<HivtOutput>> ForwardScenes(absl::Span<const HivtInput> scenes) const;

  // One forward of `input` (one scene, or several batched with BatchInputs) with libtorch's
  // intra-op threads. INVALID_ARGUMENT naming the field when the input does not match the
  // options.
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
