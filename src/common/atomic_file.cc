#include "common/atomic_file.h"

#include <fstream>
#include <system_error>

#include <absl/strings/str_cat.h>

namespace hivt {

absl::Status WriteFileAtomically(const std::filesystem::path& path, absl::string_view bytes) {
  const std::filesystem::path partial = path.string() + ".partial";
  {
    std::ofstream out(partial, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out.flush()) {
      return absl::UnavailableError(absl::StrCat(partial.string(), ": write failed"));
    }
  }
  std::error_code error;
  std::filesystem::rename(partial, path, error);
  if (error) return absl::UnavailableError(absl::StrCat(path.string(), ": ", error.message()));
  return absl::OkStatus();
}

}  // namespace hivt
