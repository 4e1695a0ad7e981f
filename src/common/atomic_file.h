// Files replaced whole: readers (a resuming trainer, a server loading weights) see the old file
// or the new one, never half of one.
#pragma once

#include <filesystem>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>

namespace hivt {

// Writes `bytes` to `path`.partial, then renames it over `path`. UNAVAILABLE naming the file when
// either step fails (the partial file may then be left behind).
absl::Status WriteFileAtomically(const std::filesystem::path& path, absl::string_view bytes);

}  // namespace hivt
