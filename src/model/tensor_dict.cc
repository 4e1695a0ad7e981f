#include "model/tensor_dict.h"

#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <ATen/core/Dict.h>
#include <absl/status/status.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>
#include <c10/util/Exception.h>
#include <torch/serialize.h>

#include "common/atomic_file.h"

namespace hivt::model {

absl::StatusOr<TensorDict> LoadTensorDict(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
  try {
    const c10::IValue value = torch::pickle_load(bytes);
    if (!value.isGenericDict()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path.string(), ": not a dict of str -> Tensor (", value.tagKind(), ")"));
    }
    TensorDict dict;
    for (const auto& entry : value.toGenericDict()) {
      if (!entry.key().isString() || !entry.value().isTensor()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path.string(), ": every entry must map a str to a Tensor; found ",
                         entry.key().tagKind(), " -> ", entry.value().tagKind()));
      }
      dict.emplace_back(entry.key().toStringRef(), entry.value().toTensor());
    }
    return dict;
  } catch (const c10::Error& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(path.string(), ": not a torch.save zip file: ", e.what_without_backtrace()));
  }
}

absl::Status SaveTensorDict(const TensorDict& dict, const std::filesystem::path& path) {
  std::vector<char> bytes;
  try {
    c10::Dict<std::string, at::Tensor> entries;
    for (const auto& [name, tensor] : dict) {
      entries.insert(name, tensor.detach().to(at::kCPU).contiguous());
    }
    bytes = torch::pickle_save(c10::IValue(entries));
  } catch (const c10::Error& e) {
    return absl::InternalError(
        absl::StrCat(path.string(), ": cannot serialise: ", e.what_without_backtrace()));
  }
  return WriteFileAtomically(path, absl::string_view(bytes.data(), bytes.size()));
}

const at::Tensor* FindTensor(const TensorDict& dict, absl::string_view name) {
  for (const auto& [key, tensor] : dict) {
    if (key == name) return &tensor;
  }
  return nullptr;
}

std::string Shape(const at::Tensor& tensor) {
  return absl::StrCat("[", absl::StrJoin(tensor.sizes(), ", "), "]");
}

}  // namespace hivt::model
