#include "map/tiled_lane_store.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <system_error>
#include <utility>

#include <absl/strings/str_cat.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "common/mutex.h"
#include "common/status_macros.h"
#include "map/piece_search.h"
#include "map/tiled_lane_store_format.h"

namespace hivt::map {
namespace {

// errno as text; std::strerror shares one buffer between threads.
std::string ErrnoMessage() { return std::error_code(errno, std::generic_category()).message(); }

using internal::TileCoordinate;
using internal::TileEntry;

struct RunRecord {
  int64_t polyline_id;
  int32_t first_segment_index;
  uint32_t first_vertex;
};
static_assert(sizeof(RunRecord) == internal::TileLayout::kRunBytes);
static_assert(sizeof(Point2) == 16);

// A piece a query found in a tile: its local segment number and its edge's start vertex.
struct Hit {
  uint32_t segment;
  uint32_t vertex;
};

// Tiles along each axis that a point's query square (grown by a millimetre) overlaps.
struct TileRange {
  int32_t min_x = 0;
  int32_t max_x = -1;
  int32_t min_y = 0;
  int32_t max_y = -1;
  bool Contains(int32_t x, int32_t y) const {
    return x >= min_x && x <= max_x && y >= min_y && y <= max_y;
  }
};

absl::Status ReadAt(int fd, char* out, size_t size, uint64_t offset, const std::string& file) {
  size_t done = 0;
  while (done < size) {
    const ssize_t n = pread(fd, out + done, size - done, static_cast<off_t>(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      return absl::InvalidArgumentError(absl::StrCat(file, ": cannot read: ", ErrnoMessage()));
    }
    if (n == 0) return absl::InvalidArgumentError(absl::StrCat(file, ": truncated"));
    done += static_cast<size_t>(n);
  }
  return absl::OkStatus();
}

// An open store file, closed when the last user goes.
class OpenFile {
 public:
  explicit OpenFile(int fd) : fd_(fd) {}
  OpenFile(const OpenFile&) = delete;
  OpenFile& operator=(const OpenFile&) = delete;
  ~OpenFile() { close(fd_); }
  int fd() const { return fd_; }

 private:
  int fd_;
};

absl::StatusOr<std::shared_ptr<OpenFile>> OpenStoreFile(const std::string& file,
                                                        uint64_t& file_bytes) {
  const int fd = open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    return absl::NotFoundError(absl::StrCat(file, ": cannot open: ", ErrnoMessage()));
  }
  auto open_file = std::make_shared<OpenFile>(fd);
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    return absl::InvalidArgumentError(absl::StrCat(file, ": not a regular file"));
  }
  file_bytes = static_cast<uint64_t>(st.st_size);
  return open_file;
}

absl::Status ReadHeader(int fd, uint64_t file_bytes, const std::string& file,
                        TiledLaneStoreInfo& info, std::vector<TileEntry>& tiles) {
  std::string fixed(std::min<uint64_t>(internal::kFixedHeaderBytes, file_bytes), '\0');
  HIVT_RETURN_IF_ERROR(ReadAt(fd, fixed.data(), fixed.size(), 0, file));
  uint32_t header_bytes = 0;
  HIVT_RETURN_IF_ERROR(internal::CheckFixedHeader(fixed, file_bytes, file, header_bytes));
  std::string header(header_bytes, '\0');
  HIVT_RETURN_IF_ERROR(ReadAt(fd, header.data(), header.size(), 0, file));
  return internal::DecodeHeader(header, file_bytes, file, info, tiles);
}

}  // namespace

// One tile's blob, mapped read-only and validated; unmapped when the last holder drops it.
class MappedTile {
 public:
  static absl::StatusOr<std::shared_ptr<const MappedTile>> Map(
      const std::shared_ptr<OpenFile>& file, const TileEntry& entry, const TiledLaneStoreInfo& info,
      std::shared_ptr<std::atomic<int64_t>> live_bytes) {
    static const uint64_t kPage = static_cast<uint64_t>(sysconf(_SC_PAGESIZE));
    const uint64_t map_offset = entry.offset / kPage * kPage;
    const size_t map_bytes = static_cast<size_t>(entry.offset + entry.bytes - map_offset);
    void* base = mmap(nullptr, map_bytes, PROT_READ, MAP_PRIVATE, file->fd(),
                      static_cast<off_t>(map_offset));
    if (base == MAP_FAILED) {
      return absl::ResourceExhaustedError(absl::StrCat(info.file.string(), ": cannot map tile (",
                                                       entry.tile_x, ", ", entry.tile_y,
                                                       "): ", ErrnoMessage()));
    }
    std::shared_ptr<MappedTile> tile(new MappedTile(base, map_bytes, std::move(live_bytes)));
    tile->blob_ = static_cast<const char*>(base) + (entry.offset - map_offset);
    HIVT_RETURN_IF_ERROR(tile->Validate(entry, info));
    return std::shared_ptr<const MappedTile>(std::move(tile));
  }

  MappedTile(const MappedTile&) = delete;
  MappedTile& operator=(const MappedTile&) = delete;
  ~MappedTile() {
    munmap(base_, map_bytes_);
    live_bytes_->fetch_sub(static_cast<int64_t>(map_bytes_));
  }

  size_t map_bytes() const { return map_bytes_; }
  uint32_t num_segments() const { return counts_.num_segments; }
  uint32_t num_vertices() const { return counts_.num_vertices; }

  int64_t ResidentBytes() const {
    static const size_t kPage = static_cast<size_t>(sysconf(_SC_PAGESIZE));
    std::vector<unsigned char> pages((map_bytes_ + kPage - 1) / kPage);
    if (mincore(base_, map_bytes_, pages.data()) != 0) return 0;
    int64_t resident = 0;
    for (unsigned char page : pages) resident += (page & 1) != 0 ? static_cast<int64_t>(kPage) : 0;
    return resident;
  }

  // The pieces that start in this tile strictly within `radius_m` of `point`, once each.
  void CollectNear(const Point2& point, double radius_m, std::vector<uint64_t>& seen,
                   std::vector<Hit>& hits) const {
    const int64_t cells_x = counts_.cells_x;
    const int64_t cells_y = counts_.cells_y;
    const int64_t ix_lo =
        internal::CellCoordinate(point.x_m - radius_m, min_x_m_, cell_m_, cells_x);
    const int64_t ix_hi =
        internal::CellCoordinate(point.x_m + radius_m, min_x_m_, cell_m_, cells_x);
    const int64_t iy_lo =
        internal::CellCoordinate(point.y_m - radius_m, min_y_m_, cell_m_, cells_y);
    const int64_t iy_hi =
        internal::CellCoordinate(point.y_m + radius_m, min_y_m_, cell_m_, cells_y);
    for (int64_t iy = iy_lo; iy <= iy_hi; ++iy) {
      for (int64_t ix = ix_lo; ix <= ix_hi; ++ix) {
        const size_t cell = static_cast<size_t>(iy * cells_x + ix);
        for (uint32_t e = cell_begin_[cell]; e < cell_begin_[cell + 1]; ++e) {
          CollectPiecesNear(cell_entries_[e], point, radius_m, seen, hits);
        }
      }
    }
  }

  LaneSegment Segment(const Hit& hit) const {
    const RunRecord* run =
        std::upper_bound(runs_, runs_ + counts_.num_runs, hit.vertex,
                         [](uint32_t v, const RunRecord& r) { return v < r.first_vertex; }) -
        1;
    const int32_t first = vertex_first_segment_[hit.vertex];
    const uint32_t pieces = static_cast<uint32_t>(vertex_first_segment_[hit.vertex + 1] - first);
    const uint32_t piece = hit.segment - static_cast<uint32_t>(first);
    const Point2& a = vertices_[hit.vertex];
    const Point2& b = vertices_[hit.vertex + 1];
    LaneSegment segment;
    segment.polyline_id = run->polyline_id;
    segment.segment_index = run->first_segment_index + (static_cast<int32_t>(hit.segment) -
                                                        vertex_first_segment_[run->first_vertex]);
    segment.start_city_m = PointAlongEdge(a, b, piece, pieces);
    segment.end_city_m = PointAlongEdge(a, b, piece + 1, pieces);
    segment.is_intersection =
        static_cast<uint8_t>(intersection_bits_[hit.segment / 64] >> (hit.segment % 64) & 1);
    return segment;
  }

 private:
  MappedTile(void* base, size_t map_bytes, std::shared_ptr<std::atomic<int64_t>> live_bytes)
      : base_(base), map_bytes_(map_bytes), live_bytes_(std::move(live_bytes)) {
    live_bytes_->fetch_add(static_cast<int64_t>(map_bytes_));
  }

  template <typename T>
  const T* At(size_t offset) const {
    return reinterpret_cast<const T*>(blob_ + offset);
  }

  // What LaneIndex::CollectPiecesNear does for an edge, for the pieces that start in this tile.
  void CollectPiecesNear(uint32_t vertex, const Point2& point, double radius_m,
                         std::vector<uint64_t>& seen, std::vector<Hit>& hits) const {
    internal::CollectPiecesNear(
        vertices_, vertex_first_segment_, vertex, point, radius_m, seen,
        [this](const Point2& start) {  // not another tile's piece of a border edge
          return TileCoordinate(start.x_m, tile_size_m_) == tile_x_ &&
                 TileCoordinate(start.y_m, tile_size_m_) == tile_y_;
        },
        [&hits, vertex](uint32_t s) {
          hits.push_back(Hit{s, vertex});
        });
  }

  absl::Status Validate(const TileEntry& entry, const TiledLaneStoreInfo& info) {
    const std::string where =
        absl::StrCat(info.file.string(), ": not a valid lane store: tile (", entry.tile_x, ", ",
                     entry.tile_y, ") at byte ", entry.offset, ": ");
    auto corrupt = [&](absl::string_view what) {
      return absl::InvalidArgumentError(absl::StrCat(where, what));
    };
    if (internal::Checksum64(blob_, entry.bytes) != entry.checksum) {
      return corrupt("checksum mismatch");
    }
    uint32_t magic = 0;
    std::memcpy(&magic, blob_, sizeof(magic));
    std::memcpy(&tile_x_, blob_ + 8, sizeof(tile_x_));
    std::memcpy(&tile_y_, blob_ + 12, sizeof(tile_y_));
    std::memcpy(&counts_, blob_ + 16, sizeof(counts_));
    if (magic != internal::kTileMagic) return corrupt("no tile magic");
    if (tile_x_ != entry.tile_x || tile_y_ != entry.tile_y) {
      return corrupt("its coordinates differ from the directory's");
    }
    const uint32_t cells_per_axis =
        internal::CellsPerTileAxis(info.tile_size_m, info.index.cell_size_m);
    if (counts_.cells_x != cells_per_axis || counts_.cells_y != cells_per_axis) {
      return corrupt("a grid of another size than its tile");
    }
    const internal::TileLayout layout = internal::LayoutOf(counts_);
    if (layout.total != entry.bytes || counts_.num_segments != entry.num_segments ||
        counts_.num_vertices != entry.num_vertices) {
      return corrupt("its counts do not match its size");
    }
    runs_ = At<RunRecord>(layout.runs);
    vertices_ = At<Point2>(layout.vertices);
    vertex_first_segment_ = At<int32_t>(layout.vertex_first_segment);
    intersection_bits_ = At<uint64_t>(layout.intersection_bits);
    cell_begin_ = At<uint32_t>(layout.cell_begin);
    cell_entries_ = At<uint32_t>(layout.cell_entries);
    tile_size_m_ = info.tile_size_m;
    cell_m_ = info.index.cell_size_m;
    min_x_m_ = static_cast<double>(tile_x_) * tile_size_m_;
    min_y_m_ = static_cast<double>(tile_y_) * tile_size_m_;

    const uint32_t num_vertices = counts_.num_vertices;
    if (num_vertices == 0 || counts_.num_runs == 0) return corrupt("no lanes");
    if (vertex_first_segment_[0] != 0 ||
        vertex_first_segment_[num_vertices] != static_cast<int32_t>(counts_.num_segments) ||
        static_cast<int32_t>(counts_.num_segments) < 0) {
      return corrupt("segment numbers out of range");
    }
    for (uint32_t r = 0; r < counts_.num_runs; ++r) {
      const uint32_t begin = runs_[r].first_vertex;
      const uint32_t end = r + 1 < counts_.num_runs ? runs_[r + 1].first_vertex : num_vertices;
      if ((r == 0 && begin != 0) || end < begin + 2 || end > num_vertices) {
        return corrupt(absl::StrCat("run ", r, ": vertices out of range"));
      }
      for (uint32_t v = begin; v < end; ++v) {
        if (!internal::IsFinite(vertices_[v])) return corrupt("a non-finite vertex");
        const int64_t pieces =
            int64_t{vertex_first_segment_[v + 1]} - int64_t{vertex_first_segment_[v]};
        if (v + 1 < end ? pieces < 1 : pieces != 0) {
          return corrupt(absl::StrCat("vertex ", v, ": ", pieces, " pieces"));
        }
      }
      const int64_t last_index = int64_t{runs_[r].first_segment_index} +
                                 int64_t{vertex_first_segment_[end]} -
                                 int64_t{vertex_first_segment_[begin]};
      if (runs_[r].first_segment_index < 0 || last_index > std::numeric_limits<int32_t>::max()) {
        return corrupt(absl::StrCat("run ", r, ": segment indices out of range"));
      }
    }
    const size_t num_cells = size_t{counts_.cells_x} * counts_.cells_y;
    if (cell_begin_[0] != 0 || cell_begin_[num_cells] != counts_.num_cell_entries) {
      return corrupt("grid out of range");
    }
    for (size_t c = 0; c < num_cells; ++c) {
      if (cell_begin_[c] > cell_begin_[c + 1]) return corrupt("grid out of order");
    }
    for (uint32_t e = 0; e < counts_.num_cell_entries; ++e) {
      if (cell_entries_[e] + 1 >= num_vertices) return corrupt("a grid entry out of range");
    }
    return absl::OkStatus();
  }

  void* base_;
  size_t map_bytes_;
  std::shared_ptr<std::atomic<int64_t>> live_bytes_;
  const char* blob_ = nullptr;
  int32_t tile_x_ = 0;
  int32_t tile_y_ = 0;
  internal::TileCounts counts_;
  const RunRecord* runs_ = nullptr;
  const Point2* vertices_ = nullptr;
  const int32_t* vertex_first_segment_ = nullptr;
  const uint64_t* intersection_bits_ = nullptr;
  const uint32_t* cell_begin_ = nullptr;
  const uint32_t* cell_entries_ = nullptr;
  double tile_size_m_ = 0.0;
  double cell_m_ = 0.0;
  double min_x_m_ = 0.0;
  double min_y_m_ = 0.0;
};

using PinnedTiles = std::vector<std::pair<size_t, std::shared_ptr<const MappedTile>>>;

class TiledLaneStore::Core {
 public:
  Core(TiledLaneStoreInfo info, std::vector<TileEntry> tiles, std::shared_ptr<OpenFile> file,
       const TiledLaneStoreOptions& options)
      : info_(std::move(info)),
        tiles_(std::move(tiles)),
        file_(std::move(file)),
        options_(options),
        slots_(tiles_.size()) {
    for (const TileEntry& tile : tiles_) {
      min_tile_x_ = std::min(min_tile_x_, tile.tile_x);
      max_tile_x_ = std::max(max_tile_x_, tile.tile_x);
      min_tile_y_ = std::min(min_tile_y_, tile.tile_y);
      max_tile_y_ = std::max(max_tile_y_, tile.tile_y);
    }
  }

  const TiledLaneStoreInfo& info() const { return info_; }

  TiledLaneStoreUsage Usage() const {
    TiledLaneStoreUsage usage;
    std::vector<std::shared_ptr<const MappedTile>> held;
    {
      hivt::MutexLock lock(&mu_);
      for (const Slot& slot : slots_) {
        if (slot.tile != nullptr) held.push_back(slot.tile);
      }
      usage.tiles_loaded = tiles_loaded_;
      usage.tiles_evicted = tiles_evicted_;
    }
    usage.tiles_mapped = static_cast<int64_t>(held.size());
    usage.mapped_bytes = live_bytes_->load();
    for (const auto& tile : held) {
      usage.resident_bytes += tile->ResidentBytes();
      usage.vertices_mapped += tile->num_vertices();
    }
    return usage;
  }

  // Per point, the tiles its query square overlaps (empty for a non-finite point).
  std::vector<TileRange> RangesOf(absl::Span<const Point2> points, double radius_m) const {
    std::vector<TileRange> ranges(points.size());
    if (!(radius_m > 0.0) || tiles_.empty()) return ranges;
    const double reach_m = radius_m + 1e-3;
    for (size_t i = 0; i < points.size(); ++i) {
      if (!internal::IsFinite(points[i])) continue;
      const double t = info_.tile_size_m;
      TileRange& range = ranges[i];
      range.min_x = std::max(min_tile_x_, TileCoordinate(points[i].x_m - reach_m, t));
      range.max_x = std::min(max_tile_x_, TileCoordinate(points[i].x_m + reach_m, t));
      range.min_y = std::max(min_tile_y_, TileCoordinate(points[i].y_m - reach_m, t));
      range.max_y = std::min(max_tile_y_, TileCoordinate(points[i].y_m + reach_m, t));
    }
    return ranges;
  }

  // Directory positions of the non-empty tiles some range overlaps, ascending.
  std::vector<size_t> TilesIn(const std::vector<TileRange>& ranges) const {
    std::vector<size_t> found;
    for (const TileRange& range : ranges) {
      if (range.max_x < range.min_x || range.max_y < range.min_y) continue;
      const int64_t area =
          (int64_t{range.max_x} - range.min_x + 1) * (int64_t{range.max_y} - range.min_y + 1);
      if (area > static_cast<int64_t>(tiles_.size())) {
        for (size_t t = 0; t < tiles_.size(); ++t) {
          if (range.Contains(tiles_[t].tile_x, tiles_[t].tile_y)) found.push_back(t);
        }
        continue;
      }
      for (int32_t y = range.min_y; y <= range.max_y; ++y) {
        auto it = std::lower_bound(tiles_.begin(), tiles_.end(), std::make_pair(y, range.min_x),
                                   [](const TileEntry& e, const std::pair<int32_t, int32_t>& key) {
                                     return std::make_pair(e.tile_y, e.tile_x) < key;
                                   });
        for (; it != tiles_.end() && it->tile_y == y && it->tile_x <= range.max_x; ++it) {
          found.push_back(static_cast<size_t>(it - tiles_.begin()));
        }
      }
    }
    std::sort(found.begin(), found.end());
    found.erase(std::unique(found.begin(), found.end()), found.end());
    return found;
  }

  // The tile at directory position `t`, mapped (and validated) on first use.
  absl::StatusOr<std::shared_ptr<const MappedTile>> Pin(size_t t) const {
    {
      hivt::MutexLock lock(&mu_);
      if (slots_[t].tile != nullptr) {
        slots_[t].last_used = ++tick_;
        return slots_[t].tile;
      }
    }
    HIVT_ASSIGN_OR_RETURN(std::shared_ptr<const MappedTile> mapped,
                          MappedTile::Map(file_, tiles_[t], info_, live_bytes_));
    std::vector<std::shared_ptr<const MappedTile>> evicted;  // unmapped outside the lock
    hivt::MutexLock lock(&mu_);
    Slot& slot = slots_[t];
    slot.last_used = ++tick_;
    if (slot.tile != nullptr) return slot.tile;  // another query mapped it meanwhile
    slot.tile = mapped;
    cached_bytes_ += static_cast<int64_t>(mapped->map_bytes());
    ++tiles_loaded_;
    while (cached_bytes_ > options_.memory_budget_bytes) {
      Slot* oldest = nullptr;
      for (Slot& other : slots_) {
        if (other.tile != nullptr && &other != &slot &&
            (oldest == nullptr || other.last_used < oldest->last_used)) {
          oldest = &other;
        }
      }
      if (oldest == nullptr) break;
      cached_bytes_ -= static_cast<int64_t>(oldest->tile->map_bytes());
      evicted.push_back(std::move(oldest->tile));
      oldest->tile = nullptr;
      ++tiles_evicted_;
    }
    return mapped;
  }

  absl::StatusOr<PinnedTiles> PinAll(const std::vector<size_t>& tiles) const {
    PinnedTiles pinned;
    pinned.reserve(tiles.size());
    for (size_t t : tiles) {
      HIVT_ASSIGN_OR_RETURN(std::shared_ptr<const MappedTile> tile, Pin(t));
      pinned.emplace_back(t, std::move(tile));
    }
    return pinned;
  }

  // The LaneSource answer, over the tiles of `held` where it has them (pinned by a scene).
  absl::StatusOr<std::vector<LaneSegment>> Query(absl::Span<const Point2> points, double radius_m,
                                                 const PinnedTiles* held) const {
    std::vector<LaneSegment> segments;
    const std::vector<TileRange> ranges = RangesOf(points, radius_m);
    std::vector<uint64_t> seen;
    std::vector<Hit> hits;
    for (size_t t : TilesIn(ranges)) {
      std::shared_ptr<const MappedTile> tile;
      if (held != nullptr) {
        auto it = std::lower_bound(held->begin(), held->end(), t,
                                   [](const auto& entry, size_t key) { return entry.first < key; });
        if (it != held->end() && it->first == t) tile = it->second;
      }
      if (tile == nullptr) {
        HIVT_ASSIGN_OR_RETURN(tile, Pin(t));
      }
      seen.assign((size_t{tile->num_segments()} + 63) / 64, 0);
      hits.clear();
      for (size_t i = 0; i < points.size(); ++i) {
        if (ranges[i].Contains(tiles_[t].tile_x, tiles_[t].tile_y)) {
          tile->CollectNear(points[i], radius_m, seen, hits);
        }
      }
      for (const Hit& hit : hits) segments.push_back(tile->Segment(hit));
    }
    std::sort(segments.begin(), segments.end(), [](const LaneSegment& a, const LaneSegment& b) {
      return std::make_pair(a.polyline_id, a.segment_index) <
             std::make_pair(b.polyline_id, b.segment_index);
    });
    return segments;
  }

 private:
  struct Slot {
    std::shared_ptr<const MappedTile> tile;  // null: not held by the store
    int64_t last_used = 0;
  };

  const TiledLaneStoreInfo info_;
  const std::vector<TileEntry> tiles_;  // the directory, by y then x
  const std::shared_ptr<OpenFile> file_;
  const TiledLaneStoreOptions options_;
  const std::shared_ptr<std::atomic<int64_t>> live_bytes_ =
      std::make_shared<std::atomic<int64_t>>(0);
  int32_t min_tile_x_ = std::numeric_limits<int32_t>::max();
  int32_t max_tile_x_ = std::numeric_limits<int32_t>::min();
  int32_t min_tile_y_ = std::numeric_limits<int32_t>::max();
  int32_t max_tile_y_ = std::numeric_limits<int32_t>::min();

  mutable hivt::Mutex mu_;  // never held while a tile is mapped or validated
  mutable std::vector<Slot> slots_ ABSL_GUARDED_BY(mu_);
  mutable int64_t tick_ ABSL_GUARDED_BY(mu_) = 0;
  mutable int64_t cached_bytes_ ABSL_GUARDED_BY(mu_) = 0;
  mutable int64_t tiles_loaded_ ABSL_GUARDED_BY(mu_) = 0;
  mutable int64_t tiles_evicted_ ABSL_GUARDED_BY(mu_) = 0;
};

namespace {

// The lanes of one scene: its tiles stay mapped while it lives.
class SceneLanes final : public LaneSource {
 public:
  SceneLanes(std::shared_ptr<const TiledLaneStore::Core> core, PinnedTiles tiles)
      : core_(std::move(core)), tiles_(std::move(tiles)) {}

  absl::StatusOr<std::vector<LaneSegment>> LaneSegmentsNear(absl::Span<const Point2> points_city_m,
                                                            double radius_m) const override {
    return core_->Query(points_city_m, radius_m, &tiles_);
  }

 private:
  std::shared_ptr<const TiledLaneStore::Core> core_;
  PinnedTiles tiles_;  // by directory position
};

}  // namespace

absl::Status TiledLaneStoreOptions::Validate() const {
  if (memory_budget_bytes < 0) {
    return absl::InvalidArgumentError("memory_budget_bytes: must not be negative");
  }
  return absl::OkStatus();
}

std::filesystem::path TiledLaneStore::StoreFile(const std::filesystem::path& dir) {
  return dir / internal::kStoreFileName;
}

namespace {

// A store's file, open, with its header and tile directory read.
struct OpenedStore {
  std::shared_ptr<OpenFile> file;
  TiledLaneStoreInfo info;
  std::vector<TileEntry> tiles;
};

absl::StatusOr<OpenedStore> OpenAndReadHeader(const std::filesystem::path& dir) {
  const std::string file = TiledLaneStore::StoreFile(dir).string();
  uint64_t file_bytes = 0;
  OpenedStore opened;
  HIVT_ASSIGN_OR_RETURN(opened.file, OpenStoreFile(file, file_bytes));
  HIVT_RETURN_IF_ERROR(ReadHeader(opened.file->fd(), file_bytes, file, opened.info, opened.tiles));
  return opened;
}

}  // namespace

absl::StatusOr<TiledLaneStoreInfo> TiledLaneStore::ReadInfo(const std::filesystem::path& dir) {
  HIVT_ASSIGN_OR_RETURN(OpenedStore opened, OpenAndReadHeader(dir));
  return std::move(opened.info);
}

absl::StatusOr<std::unique_ptr<TiledLaneStore>> TiledLaneStore::Open(
    const std::filesystem::path& dir, const TiledLaneStoreOptions& options) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  HIVT_ASSIGN_OR_RETURN(OpenedStore opened, OpenAndReadHeader(dir));
  return std::unique_ptr<TiledLaneStore>(new TiledLaneStore(std::make_shared<Core>(
      std::move(opened.info), std::move(opened.tiles), std::move(opened.file), options)));
}

TiledLaneStore::TiledLaneStore(std::shared_ptr<Core> core) : core_(std::move(core)) {}
TiledLaneStore::~TiledLaneStore() = default;

const TiledLaneStoreInfo& TiledLaneStore::Info() const { return core_->info(); }

TiledLaneStoreUsage TiledLaneStore::Usage() const { return core_->Usage(); }

absl::StatusOr<std::vector<LaneSegment>> TiledLaneStore::LaneSegmentsNear(
    absl::Span<const Point2> points_city_m, double radius_m) const {
  return core_->Query(points_city_m, radius_m, nullptr);
}

absl::StatusOr<std::shared_ptr<const LaneSource>> TiledLaneStore::LanesNear(
    absl::Span<const Point2> points_city_m, double radius_m) const {
  HIVT_ASSIGN_OR_RETURN(PinnedTiles tiles,
                        core_->PinAll(core_->TilesIn(core_->RangesOf(points_city_m, radius_m))));
  return std::shared_ptr<const LaneSource>(std::make_shared<SceneLanes>(core_, std::move(tiles)));
}

}  // namespace hivt::map
