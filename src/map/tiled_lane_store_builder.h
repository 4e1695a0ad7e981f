// Writes a tiled lane store (map/tiled_lane_store.h) from an OSM extract: `hivt-map build`.
#pragma once

#include <filesystem>
#include <string>

#include <absl/status/statusor.h>

#include "geo/city_frame.h"
#include "map/osm_region.h"
#include "map/tiled_lane_store.h"

namespace hivt::map {

struct TiledLaneStoreBuildOptions {
  std::string name;             // the region's name, kept in the header
  double tile_size_m = 2000.0;  // edge of a square tile, frame metres
  // The lanes and each tile's grid; hivt-map passes RegionCacheOptions().region, what the server
  // loads whole regions with, so a store serves the lanes a whole-region load would.
  OsmRegionOptions region;
  absl::Status Validate() const;
};

struct TiledLaneStoreBuildReport {
  TiledLaneStoreInfo info;     // the header written
  double read_seconds = 0.0;   // the extract, parsed
  double lanes_seconds = 0.0;  // lanes and intersection flags in the frame, hull
  double tiles_seconds = 0.0;  // pieces into tiles, tile grids
  double write_seconds = 0.0;  // file written, synced and renamed into place
};

// Reads `osm_file`, builds its lanes in `frame` exactly as a whole-region load does
// (BuildOsmLanes with options.region.lanes over the whole file, so intersection flags near tile
// borders are those of the whole region), cuts them into tiles and writes the store to
// `out_dir`. The store is written into a sibling directory and renamed into place (swapped with
// an older store atomically), so a reader sees the old store or the new one, never half of one.
// Fails as ReadOsmRoadNetwork and BuildOsmLanes do, on invalid options, on a file without road
// nodes, and when `out_dir` exists but is neither empty nor a store.
absl::StatusOr<TiledLaneStoreBuildReport> BuildTiledLaneStore(
    const std::filesystem::path& osm_file, const geo::CityFrameParams& frame,
    const TiledLaneStoreBuildOptions& options, const std::filesystem::path& out_dir);

}  // namespace hivt::map
