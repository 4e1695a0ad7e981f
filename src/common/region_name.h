// The spelling of region names (docs/api.md section 3.2), shared by the scene files that name a
// region and the map layer that configures regions.
#pragma once

#include <string_view>

namespace hivt {

// [a-z0-9][a-z0-9._-]{0,62}: what a region other than the six AV2 cities may be called.
bool IsWellFormedRegionName(std::string_view name);

}  // namespace hivt
