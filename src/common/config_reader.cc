#include "common/config_reader.h"

#include <absl/strings/str_cat.h>
#include <yaml-cpp/yaml.h>

namespace hivt {

struct ConfigNode::Impl {
  YAML::Node node;
  std::filesystem::path base_dir;  // relative paths resolve against the file's directory
  std::string source;              // file name, for error messages
};

namespace {

template <typename T>
absl::Status ReadScalar(const YAML::Node& parent, absl::string_view key, const std::string& path,
                        absl::string_view expected, T* out) {
  const YAML::Node value = parent[std::string(key)];
  if (!value) return absl::OkStatus();
  if (!value.IsScalar()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected ", expected));
  }
  try {
    *out = value.as<T>();
  } catch (const YAML::Exception&) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": expected ", expected, ", got '", value.Scalar(), "'"));
  }
  return absl::OkStatus();
}

}  // namespace

ConfigNode::ConfigNode(std::shared_ptr<const Impl> impl, std::string path)
    : impl_(std::move(impl)), path_(std::move(path)) {}
ConfigNode::ConfigNode(const ConfigNode&) = default;
ConfigNode& ConfigNode::operator=(const ConfigNode&) = default;
ConfigNode::~ConfigNode() = default;

absl::StatusOr<ConfigNode> ConfigNode::ParseFile(const std::filesystem::path& path) {
  try {
    auto impl = std::make_shared<Impl>();
    impl->node = YAML::LoadFile(path.string());
    impl->base_dir = path.parent_path();
    impl->source = path.string();
    if (impl->node.IsNull()) impl->node = YAML::Node(YAML::NodeType::Map);
    if (!impl->node.IsMap()) {
      return absl::InvalidArgumentError(absl::StrCat(path.string(), ": expected a mapping"));
    }
    return ConfigNode(std::move(impl), "");
  } catch (const YAML::BadFile&) {
    return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open"));
  } catch (const YAML::Exception& error) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": ", error.what()));
  }
}

absl::StatusOr<ConfigNode> ConfigNode::ParseString(absl::string_view yaml, absl::string_view name) {
  try {
    auto impl = std::make_shared<Impl>();
    impl->node = YAML::Load(std::string(yaml));
    impl->base_dir = std::filesystem::current_path();
    impl->source = std::string(name);
    if (impl->node.IsNull()) impl->node = YAML::Node(YAML::NodeType::Map);
    if (!impl->node.IsMap())
      return absl::InvalidArgumentError(absl::StrCat(name, ": expected a mapping"));
    return ConfigNode(std::move(impl), "");
  } catch (const YAML::Exception& error) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": ", error.what()));
  }
}

std::string ConfigNode::KeyPath(absl::string_view key) const {
  return path_.empty() ? std::string(key) : absl::StrCat(path_, ".", key);
}

absl::Status ConfigNode::CheckKeys(std::initializer_list<absl::string_view> allowed) const {
  for (const auto& entry : impl_->node) {
    const std::string key = entry.first.as<std::string>();
    bool known = false;
    for (absl::string_view name : allowed) known = known || name == key;
    if (!known) return absl::InvalidArgumentError(absl::StrCat(KeyPath(key), ": unknown key"));
  }
  return absl::OkStatus();
}

std::vector<std::string> ConfigNode::Keys() const {
  std::vector<std::string> keys;
  for (const auto& entry : impl_->node) keys.push_back(entry.first.as<std::string>());
  return keys;
}

absl::Status ConfigNode::Read(absl::string_view key, int* out) const {
  return ReadScalar(impl_->node, key, KeyPath(key), "an integer", out);
}
absl::Status ConfigNode::Read(absl::string_view key, double* out) const {
  return ReadScalar(impl_->node, key, KeyPath(key), "a number", out);
}
absl::Status ConfigNode::Read(absl::string_view key, bool* out) const {
  return ReadScalar(impl_->node, key, KeyPath(key), "true or false", out);
}
absl::Status ConfigNode::Read(absl::string_view key, std::string* out) const {
  return ReadScalar(impl_->node, key, KeyPath(key), "a string", out);
}

absl::Status ConfigNode::ReadPath(absl::string_view key, std::string* out) const {
  std::string value;
  absl::Status status = Read(key, &value);
  if (!status.ok() || value.empty()) return status;
  std::filesystem::path path(value);
  *out = path.is_absolute() ? value : (impl_->base_dir / path).lexically_normal().string();
  return absl::OkStatus();
}

bool ConfigNode::HasMapping(absl::string_view key) const {
  const YAML::Node value = impl_->node[std::string(key)];
  return value && value.IsMap();
}

absl::StatusOr<std::optional<ConfigNode>> ConfigNode::Child(absl::string_view key) const {
  const YAML::Node value = impl_->node[std::string(key)];
  if (!value) return std::optional<ConfigNode>();
  if (!value.IsMap())
    return absl::InvalidArgumentError(absl::StrCat(KeyPath(key), ": expected a mapping"));
  auto impl = std::make_shared<Impl>(Impl{value, impl_->base_dir, impl_->source});
  return std::optional<ConfigNode>(ConfigNode(std::move(impl), KeyPath(key)));
}

}  // namespace hivt
