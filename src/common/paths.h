// Where the large shared fixtures live (HIVT_SHARED_DIR, default ../shared) and the repo's data.
#pragma once

#include <filesystem>
#include <string_view>

namespace hivt {

// The shared data root: $HIVT_SHARED_DIR if set, else "../shared" relative to the source tree.
std::filesystem::path SharedDir();

// SharedDir() / relative. The file need not exist; callers check and say which path is missing.
std::filesystem::path SharedPath(std::string_view relative);

// The repository root this binary was built from (for bundled data in data/ and models/).
std::filesystem::path SourceDir();

// Where the server's bundled assets live (models/, data/osm/): the HIVT_ASSETS_DIR the build was
// configured with, the source tree unless an install or image chose another place.
std::filesystem::path AssetsDir();

}  // namespace hivt
