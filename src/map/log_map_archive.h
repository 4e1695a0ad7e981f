// How Argoverse 2 names a log's HD map file: log_map_archive_<log id>.json (motion forecasting)
// or log_map_archive_<log id>____<CITY>_city_<n>.json (sensor logs). Header-only, so that
// hivt::scene can find a scene directory's map without the map loaders.
#pragma once

#include <absl/strings/match.h>
#include <absl/strings/string_view.h>

namespace hivt::map {

inline constexpr absl::string_view kLogMapArchivePrefix = "log_map_archive_";
inline constexpr absl::string_view kLogMapArchiveSuffix = ".json";

inline bool IsLogMapArchiveName(absl::string_view file_name) {
  return absl::StartsWith(file_name, kLogMapArchivePrefix) &&
         absl::EndsWith(file_name, kLogMapArchiveSuffix);
}

}  // namespace hivt::map
