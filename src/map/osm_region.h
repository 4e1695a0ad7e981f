// An OSM region: the lanes of one OSM file in its region's frame and their lane index. The server's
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

#include "geo/city_frame.h"
#include "map/lane_index.h"
#include "map/osm_lanes.h"
#include "map/osm_loader.h"
#include "map/region_area.h"
#include "map/tiled_lane_store.h"

namespace hivt::map {

// How an OSM file becomes a region. The tools pass RegionCacheOptions().region: what the server
// loads its regions with.
struct OsmRegionOptions {
  OsmLaneOptions lanes;
  LaneIndexOptions index;
  absl::Status Validate() const;
};

// The lanes a RegionCache holds under one name: an OSM region, or a preloaded Lanelet2 map
// (RegionCacheOptions::load), whose `report` then stays empty.
struct MapRegion {
  std::string name;            // the region's name: an AV2 code ("PIT") or the configured name
  geo::CityFrameParams frame;  // the frame its lanes are in
  RegionArea area;             // where it serves: the file's stated bounds, else its roads' hull
  std::filesystem::path source_path;
  std::string source_sha256;
  int64_t version = 0;  // 1 for the first load of a region, +1 per reload
  // What the load found; the polylines themselves are not kept, the index holds their geometry.
  OsmLoadReport report;
  LaneIndex index;  // a file loaded whole
  // A tiled store (hivt-map build) instead: its tiles are mapped as scenes touch them, within the
  // store's own memory budget, and `index` stays empty.
  std::shared_ptr<const TiledLaneStore> store;
  double load_seconds = 0.0;
  int64_t resident_bytes = 0;  // a tiled store: its header and directory, not its mapped tiles

  // The region's lanes, whichever holds them.
  const LaneSource& lanes() const {
    return store != nullptr ? static_cast<const LaneSource&>(*store) : index;
  }
  int64_t num_segments() const {
    return store != nullptr ? store->Info().num_segments : index.num_segments();
  }
};

// The tiled store in directory `dir` (hivt-map build), opened as load `version` of the region
// `name`: its header and directory only, the tiles mapped later within `store_options`' budget.
// Fails as TiledLaneStore::Open does, and with INVALID_ARGUMENT when the store was built in
// another frame than `frame`.
absl::StatusOr<std::shared_ptr<const MapRegion>> OpenTiledRegion(
    const std::filesystem::path& dir, std::string_view name, const geo::CityFrameParams& frame,
    const TiledLaneStoreOptions& store_options, int64_t version = 1);

// A frame's UTM scale error passes 0.2 % beyond this distance from its zone's central meridian
// (about 6 degrees of longitude at 50 N): a region reaching farther is refused, to be split or
// given another zone.
inline constexpr double kMaxDistanceFromCentralMeridianM = 440'000.0;

// The lanes of `file` (.osm, .osm.bz2, .osm.gz or .osm.pbf) in the frame of the city
// `city_code_or_name` (AV2 code or name, docs/spec/osm_map.md). Fails on an unknown city and as
// LoadOsmLanes does.
absl::StatusOr<OsmLanes> LoadOsmLanesInCity(const std::filesystem::path& file,
                                            std::string_view city_code_or_name,
                                            const OsmLaneOptions& options);

// The lanes of `file` in `frame` and the index over them, as load `version` of the region
// `name`. Fails as LoadOsmLanes does, and when a road node lies farther than
// kMaxDistanceFromCentralMeridianM from the frame's central meridian.
absl::StatusOr<std::shared_ptr<const MapRegion>> LoadOsmRegion(const std::filesystem::path& file,
                                                               std::string_view name,
                                                               const geo::CityFrameParams& frame,
                                                               const OsmRegionOptions& options,
                                                               int64_t version = 1);

}  // namespace hivt::map
