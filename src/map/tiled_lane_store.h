// TiledLaneStore: the lanes of a country-scale OSM extract on disk, cut into square tiles that are
// memory-mapped when a scene first touches them and unmapped, least recently used first, beyond a
// memory budget. `hivt-map build` writes a store (map/tiled_lane_store_builder.h); opening one
// reads its header and tile directory only, so a server starts without rebuilding anything.
//
// Tiles do not change features: a store answers every query with the segments, bit for bit and in
// the same order, that a LaneIndex built over the whole region's lanes gives. Intersection flags
// are computed over the whole region when the store is built, and a piece belongs to the tile
// that holds its start point, with the float64 vertices of its edge.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "geo/city_frame.h"
#include "map/lane_index.h"
#include "map/lane_source.h"
#include "map/osm_lanes.h"
#include "map/region_area.h"

namespace hivt::map {

struct CityBox {
  double min_x_m = 0.0;
  double min_y_m = 0.0;
  double max_x_m = 0.0;
  double max_y_m = 0.0;
};

// What a store's header says (ListRegions, and whether a store on disk was rebuilt).
struct TiledLaneStoreInfo {
  std::filesystem::path file;   // DIR/lanes.hvts
  uint32_t format_version = 0;  // of the file layout
  // 32 lower-case hex digits, new for every build: a store rebuilt in place has another.
  std::string store_version;
  int64_t built_unix_seconds = 0;
  std::string name;  // the region's name, as given to hivt-map build
  // The frame the lanes are in; code and city_name are left empty (`name` names the region).
  geo::CityFrameParams frame;
  double tile_size_m = 0.0;
  OsmLaneOptions lanes;       // what the lanes were built with
  LaneIndexOptions index;     // cell_size_m: each tile's grid
  std::string source_file;    // the extract's file name
  std::string source_sha256;  // of its bytes, lower-case hex
  int64_t source_bytes = 0;
  int64_t num_kept_nodes = 0;
  int64_t num_polylines = 0;
  int64_t num_segments = 0;
  int64_t num_intersection_segments = 0;
  int64_t num_markers = 0;
  CityBox bbox_city;  // of every lane vertex, frame metres
  // Where the region serves, as a whole-region load (LoadOsmRegion) finds it: the bounds the file
  // states, else the convex hull of its road nodes. For ListRegions and the region locator.
  RegionArea area;
  int64_t tiles_total = 0;
  int64_t file_bytes = 0;
};

struct TiledLaneStoreOptions {
  // Mapped tile bytes the store keeps; beyond it the least recently used tiles are unmapped, all
  // but the one mapped last. A tile a query (or scene lanes) still reads stays mapped until it is
  // done.
  int64_t memory_budget_bytes = int64_t{256} << 20;
  absl::Status Validate() const;
};

struct TiledLaneStoreUsage {
  int64_t tiles_mapped = 0;     // held by the store now
  int64_t mapped_bytes = 0;     // of every mapping alive, queries' included
  int64_t resident_bytes = 0;   // of the store's mappings, in memory now (mincore)
  int64_t vertices_mapped = 0;  // lane vertices (about the kept nodes) of the tiles it holds
  int64_t tiles_loaded = 0;     // mappings made since Open
  int64_t tiles_evicted = 0;    // dropped for the budget since Open
};

// Thread-safe: any number of threads query one store (and the scene lanes it hands out) at once.
class TiledLaneStore final : public LaneSource {
 public:
  // Opens DIR/lanes.hvts and reads its header and directory. NOT_FOUND when the file does not
  // exist or cannot be opened; INVALID_ARGUMENT naming the file and what is wrong for a file that
  // is not a store, of another format version, truncated or corrupt. The file stays open, so a
  // store rebuilt in place (a new file renamed over it) leaves this one reading the old file.
  static absl::StatusOr<std::unique_ptr<TiledLaneStore>> Open(
      const std::filesystem::path& dir, const TiledLaneStoreOptions& options = {});
  // The header of the store in `dir` as it is on disk now, with the same errors: cheap enough to
  // poll whether a store was rebuilt (store_version).
  static absl::StatusOr<TiledLaneStoreInfo> ReadInfo(const std::filesystem::path& dir);
  // DIR/lanes.hvts: the one file of a store, to watch for changes.
  static std::filesystem::path StoreFile(const std::filesystem::path& dir);

  ~TiledLaneStore() override;

  const TiledLaneStoreInfo& Info() const;
  TiledLaneStoreUsage Usage() const;

  // LaneSource. Maps the tiles the query touches. INVALID_ARGUMENT naming the file and tile for
  // a tile that is corrupt on disk.
  absl::StatusOr<std::vector<LaneSegment>> LaneSegmentsNear(absl::Span<const Point2> points_city_m,
                                                            double radius_m) const override;

  // The lanes of one scene: the tiles within `radius_m` of `points_city_m` mapped now and held
  // until the returned source goes, whatever the budget. It answers any query (tiles beyond those
  // are mapped when asked for), and may outlive the store.
  absl::StatusOr<std::shared_ptr<const LaneSource>> LanesNear(
      absl::Span<const Point2> points_city_m, double radius_m) const;

  class Core;  // shared with the scene lanes

 private:
  explicit TiledLaneStore(std::shared_ptr<Core> core);
  std::shared_ptr<Core> core_;
};

}  // namespace hivt::map
