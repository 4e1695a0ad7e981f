#include "map/tiled_lane_store_builder.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <optional>
#include <random>
#include <system_error>
#include <unordered_map>
#include <utility>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <fcntl.h>
#include <stdio.h>
#include <unistd.h>

#include "common/status_macros.h"
#include "map/osm_lanes.h"
#include "map/osm_loader.h"
#include "map/piece_search.h"
#include "map/tiled_lane_store_format.h"

namespace hivt::map {
namespace {

using Clock = std::chrono::steady_clock;
using internal::TileCoordinate;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

struct TileRun {
  int64_t polyline_id;
  int32_t first_segment_index;
  uint32_t first_vertex;
};

// One tile as it is filled, edge by edge in polyline order.
struct TileBuilder {
  int32_t tile_x = 0;
  int32_t tile_y = 0;
  std::vector<TileRun> runs;
  std::vector<Point2> vertices;
  std::vector<int32_t> vertex_first_segment;  // one per vertex, plus one past the last at the end
  std::vector<uint64_t> intersection_bits;
  uint32_t num_segments = 0;
  std::vector<std::pair<uint32_t, uint32_t>> cell_entries;  // (cell, edge start vertex)
  size_t last_polyline = std::numeric_limits<size_t>::max();
  size_t last_edge = 0;

  // Adds edge `edge` of polyline `polyline` (its first piece is segment `first_segment` of the
  // polyline's way) unless it is the last edge added; the local number of its start vertex.
  uint32_t AddEdge(size_t polyline, const LanePolyline& line, size_t edge, int first_segment) {
    if (last_polyline == polyline && last_edge == edge) {
      return static_cast<uint32_t>(vertices.size() - 2);
    }
    const uint32_t pieces = line.PiecesOfEdge(edge);
    if (last_polyline != polyline || last_edge + 1 != edge) {
      runs.push_back(TileRun{line.id, first_segment, static_cast<uint32_t>(vertices.size())});
      vertices.push_back(line.points_city_m[edge]);
      vertex_first_segment.push_back(static_cast<int32_t>(num_segments));
    }
    vertices.push_back(line.points_city_m[edge + 1]);
    vertex_first_segment.push_back(static_cast<int32_t>(num_segments + pieces));
    const size_t first_flag = static_cast<size_t>(first_segment - line.first_segment_index);
    intersection_bits.resize((size_t{num_segments} + pieces + 63) / 64, 0);
    const auto flags = line.segment_is_intersection.begin() + static_cast<ptrdiff_t>(first_flag);
    const bool any_flag = std::find(flags, flags + pieces, uint8_t{1}) != flags + pieces;
    for (uint32_t k = 0; any_flag && k < pieces; ++k) {
      if (line.segment_is_intersection[first_flag + k] != 0) {
        const size_t s = size_t{num_segments} + k;
        intersection_bits[s / 64] |= uint64_t{1} << (s % 64);
      }
    }
    num_segments += pieces;
    last_polyline = polyline;
    last_edge = edge;
    return static_cast<uint32_t>(vertices.size() - 2);
  }
};

uint64_t TileKey(int32_t tile_x, int32_t tile_y) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(tile_y)) << 32) |
         static_cast<uint32_t>(tile_x);
}

// Polylines by way id, then first segment index: LaneIndex's order. Fails on a polyline a lane
// index would refuse.
absl::StatusOr<std::vector<size_t>> PolylineOrder(const std::vector<LanePolyline>& polylines) {
  std::vector<size_t> order(polylines.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return std::make_pair(polylines[a].id, polylines[a].first_segment_index) <
           std::make_pair(polylines[b].id, polylines[b].first_segment_index);
  });
  for (const LanePolyline& line : polylines) {
    for (const Point2& point : line.points_city_m) {
      if (!internal::IsFinite(point)) {
        return absl::InvalidArgumentError(absl::StrCat("way ", line.id, ": non-finite point"));
      }
    }
    if (line.NumSegments() > static_cast<size_t>(std::numeric_limits<int32_t>::max()) -
                                 static_cast<size_t>(std::max(0, line.first_segment_index))) {
      return absl::InvalidArgumentError(absl::StrCat("way ", line.id, ": too many segments"));
    }
  }
  return order;
}

// Cuts polylines into tiles. (Two threads filling alternate tile rows were no faster: the work is
// first touches of fresh memory, which page faults serialise.)
class Tiler {
 public:
  Tiler(double tile_size_m, double cell_size_m)
      : tile_size_m_(tile_size_m),
        cell_size_m_(cell_size_m),
        cells_per_axis_(internal::CellsPerTileAxis(tile_size_m, cell_size_m)) {}

  void Add(const std::vector<LanePolyline>& polylines, const std::vector<size_t>& order) {
    for (size_t p : order) {
      const LanePolyline& line = polylines[p];
      int first_segment = line.first_segment_index;
      for (size_t e = 0; e + 1 < line.points_city_m.size(); ++e) {
        AddEdge(p, line, e, first_segment);
        first_segment += static_cast<int>(line.PiecesOfEdge(e));
      }
    }
  }

  // The tiles, in no order.
  std::vector<TileBuilder> Finish() {
    std::vector<TileBuilder> tiles = std::move(tiles_);
    for (TileBuilder& tile : tiles) {
      tile.vertex_first_segment.push_back(static_cast<int32_t>(tile.num_segments));
      std::sort(tile.cell_entries.begin(), tile.cell_entries.end());
      tile.cell_entries.erase(std::unique(tile.cell_entries.begin(), tile.cell_entries.end()),
                              tile.cell_entries.end());
    }
    return tiles;
  }

 private:
  TileBuilder& TileAt(int32_t tile_x, int32_t tile_y) {
    const uint64_t key = TileKey(tile_x, tile_y);
    if (key != last_key_ || last_tile_ == nullptr) {
      auto [it, added] = index_.try_emplace(key, tiles_.size());
      if (added) {
        tiles_.emplace_back();
        tiles_.back().tile_x = tile_x;
        tiles_.back().tile_y = tile_y;
      }
      last_key_ = key;
      last_tile_ = &tiles_[it->second];
    }
    return *last_tile_;
  }

  int64_t CellOf(const Point2& start, int32_t tile_x, int32_t tile_y) const {
    return internal::CellCoordinate(start.y_m, static_cast<double>(tile_y) * tile_size_m_,
                                    cell_size_m_, cells_per_axis_) *
               cells_per_axis_ +
           internal::CellCoordinate(start.x_m, static_cast<double>(tile_x) * tile_size_m_,
                                    cell_size_m_, cells_per_axis_);
  }

  // Every piece goes to the tile of its start point, with the cell of that start in the tile's
  // grid; the edge is stored in each tile that holds one of its pieces. Piece starts move
  // monotonically along each axis (so do their tiles and cells): when the first and the last
  // piece share a tile and a cell, so do all of them, the common case of a short edge.
  void AddEdge(size_t p, const LanePolyline& line, size_t e, int first_segment) {
    const Point2& a = line.points_city_m[e];
    const Point2& b = line.points_city_m[e + 1];
    const uint32_t pieces = line.PiecesOfEdge(e);
    const Point2 first = PointAlongEdge(a, b, 0, pieces);
    const Point2 last = PointAlongEdge(a, b, pieces - 1, pieces);
    const int32_t first_x = TileCoordinate(first.x_m, tile_size_m_);
    const int32_t first_y = TileCoordinate(first.y_m, tile_size_m_);
    if (first_x == TileCoordinate(last.x_m, tile_size_m_) &&
        first_y == TileCoordinate(last.y_m, tile_size_m_)) {
      const int64_t cell = CellOf(first, first_x, first_y);
      if (cell == CellOf(last, first_x, first_y)) {
        TileBuilder& tile = TileAt(first_x, first_y);
        const uint32_t vertex = tile.AddEdge(p, line, e, first_segment);
        tile.cell_entries.emplace_back(static_cast<uint32_t>(cell), vertex);
        return;
      }
    }
    TileBuilder* tile = nullptr;
    uint32_t vertex = 0;
    int64_t previous_cell = -1;
    for (uint32_t k = 0; k < pieces; ++k) {
      const Point2 start = PointAlongEdge(a, b, k, pieces);
      const int32_t tile_x = TileCoordinate(start.x_m, tile_size_m_);
      const int32_t tile_y = TileCoordinate(start.y_m, tile_size_m_);
      if (tile == nullptr || tile->tile_x != tile_x || tile->tile_y != tile_y) {
        tile = &TileAt(tile_x, tile_y);
        vertex = tile->AddEdge(p, line, e, first_segment);
        previous_cell = -1;
      }
      const int64_t cell = CellOf(start, tile_x, tile_y);
      if (cell != previous_cell) {
        tile->cell_entries.emplace_back(static_cast<uint32_t>(cell), vertex);
      }
      previous_cell = cell;
    }
  }

  const double tile_size_m_;
  const double cell_size_m_;
  const uint32_t cells_per_axis_;
  std::vector<TileBuilder> tiles_;  // grows; TileAt's pointer is refreshed after every insert
  std::unordered_map<uint64_t, size_t> index_;
  uint64_t last_key_ = 0;
  TileBuilder* last_tile_ = nullptr;
};

internal::TileCounts CountsOf(const TileBuilder& tile, uint32_t cells_per_axis) {
  return internal::TileCounts{static_cast<uint32_t>(tile.runs.size()),
                              static_cast<uint32_t>(tile.vertices.size()),
                              tile.num_segments,
                              cells_per_axis,
                              cells_per_axis,
                              static_cast<uint32_t>(tile.cell_entries.size())};
}

std::string EncodeTile(const TileBuilder& tile, uint32_t cells_per_axis) {
  const internal::TileCounts counts = CountsOf(tile, cells_per_axis);
  const internal::TileLayout layout = internal::LayoutOf(counts);
  std::string out;
  out.reserve(layout.total);
  internal::ByteWriter writer(out);
  writer.Put(internal::kTileMagic);
  writer.Put(uint32_t{0});
  writer.Put(tile.tile_x);
  writer.Put(tile.tile_y);
  writer.Put(counts);
  for (const TileRun& run : tile.runs) {
    writer.Put(run.polyline_id);
    writer.Put(run.first_segment_index);
    writer.Put(run.first_vertex);
  }
  for (const Point2& vertex : tile.vertices) {
    writer.Put(vertex.x_m);
    writer.Put(vertex.y_m);
  }
  for (int32_t first : tile.vertex_first_segment) writer.Put(first);
  writer.PadTo8();
  for (uint64_t word : tile.intersection_bits) writer.Put(word);
  const size_t num_cells = size_t{cells_per_axis} * cells_per_axis;
  size_t entry = 0;
  for (size_t cell = 0; cell <= num_cells; ++cell) {
    while (entry < tile.cell_entries.size() && tile.cell_entries[entry].first < cell) ++entry;
    writer.Put(static_cast<uint32_t>(entry));
  }
  for (const auto& [cell, vertex] : tile.cell_entries) writer.Put(vertex);
  writer.PadTo8();
  return out;
}

double Cross(const geo::LonLat& o, const geo::LonLat& a, const geo::LonLat& b) {
  return (a.lon_deg - o.lon_deg) * (b.lat_deg - o.lat_deg) -
         (a.lat_deg - o.lat_deg) * (b.lon_deg - o.lon_deg);
}

// The hull of the kept nodes, leaving out the points strictly inside the octagon of their
// extremes along x, y, x + y and x - y (most of a road network, and the same hull: those points
// are inside it), so that a country sorts thousands of points, not millions.
absl::StatusOr<RegionArea> HullOfNodes(const std::vector<OsmWayNode>& nodes) {
  // Counter-clockwise from the west: the smallest of each key.
  constexpr int kCorners = 8;
  auto key = [](int corner, const geo::LonLat& p) {
    constexpr double kSigns[kCorners][2] = {{1, 0},  {1, 1},   {0, 1},  {-1, 1},
                                            {-1, 0}, {-1, -1}, {0, -1}, {1, -1}};
    return kSigns[corner][0] * p.lon_deg + kSigns[corner][1] * p.lat_deg;
  };
  std::optional<geo::LonLat> corners[kCorners];
  for (const OsmWayNode& node : nodes) {
    if (!node.present()) continue;
    const geo::LonLat p{node.lon_deg, node.lat_deg};
    for (int c = 0; c < kCorners; ++c) {
      if (!corners[c] || key(c, p) < key(c, *corners[c])) corners[c] = p;
    }
  }
  std::vector<geo::LonLat> octagon;
  for (const std::optional<geo::LonLat>& corner : corners) {
    if (corner && (octagon.empty() || corner->lon_deg != octagon.back().lon_deg ||
                   corner->lat_deg != octagon.back().lat_deg)) {
      octagon.push_back(*corner);
    }
  }
  while (octagon.size() > 1 && octagon.front().lon_deg == octagon.back().lon_deg &&
         octagon.front().lat_deg == octagon.back().lat_deg) {
    octagon.pop_back();
  }
  auto strictly_inside = [&](const geo::LonLat& p) {
    if (octagon.size() < 3) return false;
    for (size_t i = 0; i < octagon.size(); ++i) {
      if (!(Cross(octagon[i], octagon[(i + 1) % octagon.size()], p) > 0.0)) return false;
    }
    return true;
  };
  std::vector<geo::LonLat> outer;
  for (const OsmWayNode& node : nodes) {
    const geo::LonLat p{node.lon_deg, node.lat_deg};
    if (node.present() && !strictly_inside(p)) outer.push_back(p);
  }
  return ConvexHullArea(outer);
}

std::string NewStoreVersion() {
  std::random_device random;
  std::string version;
  for (int i = 0; i < 4; ++i) absl::StrAppendFormat(&version, "%08x", random());
  return version;
}

absl::Status ErrnoError(absl::string_view what, const std::filesystem::path& path) {
  return absl::UnavailableError(absl::StrCat(
      what, " ", path.string(), ": ", std::error_code(errno, std::generic_category()).message()));
}

absl::Status WriteAll(int fd, const std::string& bytes, uint64_t offset,
                      const std::filesystem::path& path) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n =
        pwrite(fd, bytes.data() + done, bytes.size() - done, static_cast<off_t>(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return ErrnoError("cannot write", path);
    done += static_cast<size_t>(n);
  }
  return absl::OkStatus();
}

absl::Status WriteStoreFile(const std::filesystem::path& file, TiledLaneStoreInfo& info,
                            const std::vector<TileBuilder>& tiles, uint32_t cells_per_axis) {
  std::vector<internal::TileEntry> entries(tiles.size());
  const size_t header_bytes = internal::EncodeHeader(info, entries).size();
  uint64_t offset = (header_bytes + 7) / 8 * 8;
  for (size_t t = 0; t < tiles.size(); ++t) {
    entries[t].tile_x = tiles[t].tile_x;
    entries[t].tile_y = tiles[t].tile_y;
    entries[t].offset = offset;
    entries[t].bytes = internal::LayoutOf(CountsOf(tiles[t], cells_per_axis)).total;
    entries[t].num_segments = tiles[t].num_segments;
    entries[t].num_vertices = static_cast<uint32_t>(tiles[t].vertices.size());
    offset += entries[t].bytes;
  }
  info.file_bytes = static_cast<int64_t>(offset);
  info.tiles_total = static_cast<int64_t>(tiles.size());
  const int fd = open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return ErrnoError("cannot create", file);
  absl::Status status;
  for (size_t t = 0; t < tiles.size() && status.ok(); ++t) {
    const std::string blob = EncodeTile(tiles[t], cells_per_axis);
    entries[t].checksum = internal::Checksum64(blob.data(), blob.size());
    status = WriteAll(fd, blob, entries[t].offset, file);
  }
  if (status.ok()) status = WriteAll(fd, internal::EncodeHeader(info, entries), 0, file);
  if (status.ok() && fsync(fd) != 0) status = ErrnoError("cannot sync", file);
  if (close(fd) != 0 && status.ok()) status = ErrnoError("cannot close", file);
  return status;
}

// Renames `staging` to `out_dir`, swapping atomically with a store there (which is then removed).
absl::Status MoveIntoPlace(const std::filesystem::path& staging,
                           const std::filesystem::path& out_dir) {
  std::error_code error;
  if (!std::filesystem::exists(out_dir, error)) {
    if (rename(staging.c_str(), out_dir.c_str()) != 0)
      return ErrnoError("cannot rename to", out_dir);
    return absl::OkStatus();
  }
  if (!std::filesystem::is_directory(out_dir, error) ||
      (!std::filesystem::is_empty(out_dir, error) &&
       !std::filesystem::exists(out_dir / internal::kStoreFileName, error))) {
    return absl::FailedPreconditionError(
        absl::StrCat(out_dir.string(), ": exists and is not a lane store; refusing to replace it"));
  }
  if (renameat2(AT_FDCWD, staging.c_str(), AT_FDCWD, out_dir.c_str(), RENAME_EXCHANGE) != 0) {
    return ErrnoError("cannot swap the new store into", out_dir);
  }
  std::filesystem::remove_all(staging, error);  // now the old store; readers keep their open file
  return absl::OkStatus();
}

}  // namespace

absl::Status TiledLaneStoreBuildOptions::Validate() const {
  if (!(tile_size_m >= 100.0 && tile_size_m <= 100000.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("tile_size_m: must be within [100, 100000] m, got ", tile_size_m));
  }
  HIVT_RETURN_IF_ERROR(region.Validate());
  if (tile_size_m / region.index.cell_size_m > 4096.0) {
    return absl::InvalidArgumentError("tile_size_m: more than 4096 grid cells per tile edge");
  }
  return absl::OkStatus();
}

absl::StatusOr<TiledLaneStoreBuildReport> BuildTiledLaneStore(
    const std::filesystem::path& osm_file, const geo::CityFrameParams& frame,
    const TiledLaneStoreBuildOptions& options, const std::filesystem::path& out_dir) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  TiledLaneStoreBuildReport report;
  TiledLaneStoreInfo& info = report.info;
  info.format_version = internal::kStoreFormatVersion;
  info.store_version = NewStoreVersion();
  info.built_unix_seconds = static_cast<int64_t>(std::time(nullptr));
  info.name = options.name;
  info.frame.utm_zone = frame.utm_zone;
  info.frame.origin_lat_deg = frame.origin_lat_deg;
  info.frame.origin_lon_deg = frame.origin_lon_deg;
  info.frame.origin_easting_m = frame.origin_easting_m;
  info.frame.origin_northing_m = frame.origin_northing_m;
  info.tile_size_m = options.tile_size_m;
  info.lanes = options.region.lanes;
  info.index = options.region.index;
  info.source_file = osm_file.filename().string();

  Clock::time_point start = Clock::now();
  std::vector<LanePolyline> polylines;
  {
    HIVT_ASSIGN_OR_RETURN(std::optional<LonLatBox> bounds, ReadOsmFileBounds(osm_file));
    HIVT_ASSIGN_OR_RETURN(OsmRoadNetwork network, ReadOsmRoadNetwork(osm_file));
    report.read_seconds = SecondsSince(start);
    start = Clock::now();
    // Where the region serves, as a whole-region load (LoadOsmRegion) finds it: the bounds the
    // file states, else the hull of its road nodes.
    if (bounds) {
      info.area = AreaOfBox(*bounds);
    } else {
      absl::StatusOr<RegionArea> hull = HullOfNodes(network.way_nodes);
      if (!hull.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat(osm_file.string(), ": ", hull.status().message()));
      }
      info.area = *std::move(hull);
    }
    HIVT_ASSIGN_OR_RETURN(std::unique_ptr<geo::CityFrame> city_frame,
                          geo::CityFrame::Create(frame));
    HIVT_ASSIGN_OR_RETURN(OsmLanes lanes,
                          BuildOsmLanes(network, *city_frame, options.region.lanes));
    info.source_sha256 = lanes.report.source_sha256;
    info.num_kept_nodes = lanes.report.num_kept_nodes;
    info.num_polylines = lanes.report.num_polylines;
    info.num_segments = lanes.report.num_segments;
    info.num_intersection_segments = lanes.report.num_intersection_segments;
    info.num_markers = lanes.report.num_markers;
    polylines = std::move(lanes.polylines);
  }
  std::error_code error;
  info.source_bytes = static_cast<int64_t>(std::filesystem::file_size(osm_file, error));
  info.bbox_city =
      CityBox{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
              -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (const LanePolyline& line : polylines) {
    for (const Point2& p : line.points_city_m) {
      info.bbox_city.min_x_m = std::min(info.bbox_city.min_x_m, p.x_m);
      info.bbox_city.min_y_m = std::min(info.bbox_city.min_y_m, p.y_m);
      info.bbox_city.max_x_m = std::max(info.bbox_city.max_x_m, p.x_m);
      info.bbox_city.max_y_m = std::max(info.bbox_city.max_y_m, p.y_m);
    }
  }
  if (polylines.empty()) info.bbox_city = CityBox{};
  report.lanes_seconds = SecondsSince(start);

  start = Clock::now();
  HIVT_ASSIGN_OR_RETURN(const std::vector<size_t> order, PolylineOrder(polylines));
  Tiler tiler(options.tile_size_m, options.region.index.cell_size_m);
  tiler.Add(polylines, order);
  std::vector<LanePolyline>().swap(polylines);
  std::vector<TileBuilder> tiles = tiler.Finish();
  std::sort(tiles.begin(), tiles.end(), [](const TileBuilder& a, const TileBuilder& b) {
    return std::make_pair(a.tile_y, a.tile_x) < std::make_pair(b.tile_y, b.tile_x);
  });
  for (const TileBuilder& tile : tiles) {
    if (tile.vertices.size() >= std::numeric_limits<uint32_t>::max() ||
        tile.num_segments >= static_cast<uint32_t>(std::numeric_limits<int32_t>::max())) {
      return absl::InvalidArgumentError(absl::StrCat("tile (", tile.tile_x, ", ", tile.tile_y,
                                                     ") too large: use a smaller --tile-size-m"));
    }
  }
  report.tiles_seconds = SecondsSince(start);

  start = Clock::now();
  std::filesystem::path parent = out_dir.parent_path();
  if (parent.empty()) parent = ".";
  std::filesystem::create_directories(parent, error);
  const std::filesystem::path staging =
      parent / absl::StrCat(".", out_dir.filename().string(), ".partial-", getpid());
  std::filesystem::remove_all(staging, error);
  if (!std::filesystem::create_directory(staging, error)) {
    return absl::UnavailableError(
        absl::StrCat("cannot create ", staging.string(), ": ", error.message()));
  }
  absl::Status written = WriteStoreFile(
      staging / internal::kStoreFileName, info, tiles,
      internal::CellsPerTileAxis(options.tile_size_m, options.region.index.cell_size_m));
  if (written.ok()) written = MoveIntoPlace(staging, out_dir);
  if (!written.ok()) {
    std::filesystem::remove_all(staging, error);
    return written;
  }
  info.file = out_dir / internal::kStoreFileName;
  report.write_seconds = SecondsSince(start);
  return report;
}

}  // namespace hivt::map
