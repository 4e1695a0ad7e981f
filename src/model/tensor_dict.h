// TensorDict: named tensors in file order, the form of torch.save(dict of str -> Tensor).
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <ATen/core/Tensor.h>
#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

namespace hivt::model {

using TensorDict = std::vector<std::pair<std::string, at::Tensor>>;

// Reads a torch.save'd dict of str -> Tensor (zip format) with torch::pickle_load. NOT_FOUND if
// the file is missing; INVALID_ARGUMENT naming the file if it is not such a dict.
absl::StatusOr<TensorDict> LoadTensorDict(const std::filesystem::path& path);

// Writes `dict` as torch.save would (zip format, entries in order; torch.load and LoadTensorDict
// read it), through a temporary file renamed into place so that a reader never sees half a file.
// Tensors are saved detached, contiguous and on the CPU.
absl::Status SaveTensorDict(const TensorDict& dict, const std::filesystem::path& path);

// The tensor named `name`, or nullptr.
const at::Tensor* FindTensor(const TensorDict& dict, absl::string_view name);

// The sizes of `tensor` as messages show them: "[6, 8, 30, 4]".
std::string Shape(const at::Tensor& tensor);

}  // namespace hivt::model
