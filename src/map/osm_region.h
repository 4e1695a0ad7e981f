// An OSM region: the lanes of one OSM file in one city's frame and their lane index. The server's
// RegionCache and the tools that prepare what the model reads (hivt-train, hivt-synth-traffic,
// hivt-inspect) load regions here, with the server's options, so that a model learns on the lanes
// it is later served.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#include "map/lane_index.h"
#include "map/osm_lanes.h"
#include "map/osm_loader.h"

namespace hivt::map {

// How an OSM file becomes a region. The tools pass RegionCacheOptions().region: what the server
// loads its regions with.
struct OsmRegionOptions {
  OsmLaneOptions lanes;
  LaneIndexOptions index;
  absl::Status Validate() const;
};

struct OsmRegion {
  std::string city_code;
  std::filesystem::path source_path;
  std::string source_sha256;
  int64_t version = 0;  // 1 for the first load of a city, +1 per reload
  // What the load found; the polylines themselves are not kept, the index holds their geometry.
  OsmLoadReport report;
  LaneIndex index;
  double load_seconds = 0.0;
  int64_t resident_bytes = 0;
};

// The lanes of `file` (.osm, .osm.bz2, .osm.gz or .osm.pbf) in the frame of the city
// `city_code_or_name` (AV2 code or name, docs/spec/osm_map.md). Fails on an unknown city and as
// LoadOsmLanes does.
absl::StatusOr<OsmLanes> LoadOsmLanesInCity(const std::filesystem::path& file,
                                            std::string_view city_code_or_name,
                                            const OsmLaneOptions& options);

// LoadOsmLanesInCity and the index over its lanes, as load `version` of the city `city_code`.
absl::StatusOr<std::shared_ptr<const OsmRegion>> LoadOsmRegion(const std::filesystem::path& file,
                                                               std::string_view city_code,
                                                               const OsmRegionOptions& options,
                                                               int64_t version = 1);

}  // namespace hivt::map
