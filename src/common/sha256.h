// SHA-256 digests (OpenSSL) for content keys and provenance.
#pragma once

#include <filesystem>
#include <string>

#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

namespace hivt {

std::string Sha256Hex(absl::string_view bytes);

// The digest of a whole file, lower-case hex; NOT_FOUND when it cannot be read.
absl::StatusOr<std::string> FileSha256Hex(const std::filesystem::path& path);

}  // namespace hivt
