#include "common/paths.h"

#include <cstdlib>

namespace hivt {

std::filesystem::path SourceDir() { return std::filesystem::path(HIVT_SOURCE_DIR); }

std::filesystem::path AssetsDir() { return std::filesystem::path(HIVT_ASSETS_DIR); }

std::filesystem::path SharedDir() {
  if (const char* env = std::getenv("HIVT_SHARED_DIR"); env != nullptr && *env != '\0') {
    return std::filesystem::path(env);
  }
  return (SourceDir() / ".." / "shared").lexically_normal();
}

std::filesystem::path SharedPath(std::string_view relative) { return SharedDir() / relative; }

}  // namespace hivt
