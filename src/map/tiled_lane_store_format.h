// The on-disk format of a tiled lane store (TiledLaneStore), shared by its writer
// (tiled_lane_store_builder) and its reader. Internal to map/.
//
// One file, DIR/lanes.hvts, little-endian, every array 8-byte aligned:
//
//   header     magic "HVTLANES", u32 format version, u32 header bytes, u64 file bytes,
//              then the build id, region name, frame, tile size, build options, source file
//              (name, sha256, size), counts, bounding boxes (frame metres and WGS84), polygon and
//              the tile directory (tile x, y, offset, bytes, checksum, segments, vertices; sorted
//              by y then x), and last a checksum of everything before it
//   tile blobs one per non-empty tile, each at an 8-byte aligned offset after the header
//
// A tile holds every edge of which at least one piece starts in it (its start point's tile, by
// TileCoordinate): runs of consecutive edges of one polyline with their float64 vertices, the
// local segment number of each vertex's first piece, one intersection bit per piece, and a dense
// grid of cells over the tile listing edges by the cells their piece starts fall in. Pieces of a
// border edge that start in another tile are stored with it but belong to that tile.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/strings/string_view.h>

#include "map/tiled_lane_store.h"

namespace hivt::map::internal {

inline constexpr char kStoreFileName[] = "lanes.hvts";
inline constexpr char kStoreMagic[8] = {'H', 'V', 'T', 'L', 'A', 'N', 'E', 'S'};
inline constexpr uint32_t kStoreFormatVersion = 1;
inline constexpr uint32_t kTileMagic = 0x454c4954;  // "TILE"
// The fixed start of the header: magic, format version, header bytes, file bytes.
inline constexpr size_t kFixedHeaderBytes = 8 + 4 + 4 + 8;
// A header this large is corrupt, not a country: 4 M tiles of 48 directory bytes.
inline constexpr uint32_t kMaxHeaderBytes = 1u << 28;
inline constexpr size_t kMaxPolygonPoints = kMaxAreaPoints;

// The tile along one axis that holds coordinate `value_m` (floor(value / tile size)), clamped so
// that the cast cannot overflow. Writer and reader assign pieces by this one function.
inline int32_t TileCoordinate(double value_m, double tile_size_m) {
  const double tile = std::floor(value_m / tile_size_m);
  if (!(tile > -1e9)) return -1000000000;  // also catches NaN
  if (tile > 1e9) return 1000000000;
  return static_cast<int32_t>(tile);
}

// The cells along each axis of a tile's grid.
inline uint32_t CellsPerTileAxis(double tile_size_m, double cell_size_m) {
  return static_cast<uint32_t>(std::ceil(tile_size_m / cell_size_m));
}

// A fast 64-bit checksum of `bytes` (8 bytes a step), against torn writes and bit rot.
uint64_t Checksum64(const char* bytes, size_t size);

struct TileEntry {
  int32_t tile_x = 0;
  int32_t tile_y = 0;
  uint64_t offset = 0;  // from the start of the file
  uint64_t bytes = 0;
  uint64_t checksum = 0;  // Checksum64 of the blob
  uint32_t num_segments = 0;
  uint32_t num_vertices = 0;
};

struct TileCounts {
  uint32_t num_runs = 0;
  uint32_t num_vertices = 0;
  uint32_t num_segments = 0;  // local pieces, over every stored edge
  uint32_t cells_x = 0;
  uint32_t cells_y = 0;
  uint32_t num_cell_entries = 0;
};

// Byte offsets of a tile blob's arrays, and its size.
struct TileLayout {
  static constexpr size_t kHeaderBytes = 40;  // magic, reserved, tile x, y, TileCounts
  static constexpr size_t kRunBytes = 16;  // i64 polyline id, i32 first segment index, u32 vertex
  size_t runs = 0;
  size_t vertices = 0;              // f64 x, y each
  size_t vertex_first_segment = 0;  // i32, num_vertices + 1
  size_t intersection_bits = 0;     // u64, (num_segments + 63) / 64
  size_t cell_begin = 0;            // u32, cells + 1
  size_t cell_entries = 0;          // u32
  size_t total = 0;
};
TileLayout LayoutOf(const TileCounts& counts);

// The header and directory as bytes (checksum included).
std::string EncodeHeader(const TiledLaneStoreInfo& info, const std::vector<TileEntry>& tiles);

// Parses and validates a whole header (the bytes of `header_bytes` from the file's start) of a
// file of `file_bytes`. Errors are InvalidArgument naming `file` and what is wrong.
absl::Status DecodeHeader(absl::string_view bytes, uint64_t file_bytes, const std::string& file,
                          TiledLaneStoreInfo& info, std::vector<TileEntry>& tiles);

// Reads u32 header bytes out of the fixed start; InvalidArgument for a wrong magic, version or
// size.
absl::Status CheckFixedHeader(absl::string_view fixed, uint64_t file_bytes, const std::string& file,
                              uint32_t& header_bytes);

// Appends little-endian values (this library runs on little-endian hosts only: x86-64, arm64).
class ByteWriter {
 public:
  explicit ByteWriter(std::string& out) : out_(out) {}
  template <typename T>
  void Put(const T& value) {
    out_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void PutString(absl::string_view text) {
    Put(static_cast<uint32_t>(text.size()));
    out_.append(text.data(), text.size());
  }
  void PadTo8() { out_.append((8 - out_.size() % 8) % 8, '\0'); }

 private:
  std::string& out_;
};

// Reads what ByteWriter wrote; every read past the end fails the reader instead of reading.
class ByteReader {
 public:
  explicit ByteReader(absl::string_view bytes) : bytes_(bytes) {}
  template <typename T>
  bool Get(T& value) {
    if (bytes_.size() - position_ < sizeof(T)) return Fail();
    std::memcpy(&value, bytes_.data() + position_, sizeof(T));
    position_ += sizeof(T);
    return true;
  }
  bool GetString(std::string& text, size_t max_size) {
    uint32_t size = 0;
    if (!Get(size) || size > max_size || bytes_.size() - position_ < size) return Fail();
    text.assign(bytes_.data() + position_, size);
    position_ += size;
    return true;
  }
  bool ok() const { return ok_; }
  size_t position() const { return position_; }
  size_t remaining() const { return bytes_.size() - position_; }

 private:
  bool Fail() {
    ok_ = false;
    position_ = bytes_.size();
    return false;
  }
  absl::string_view bytes_;
  size_t position_ = 0;
  bool ok_ = true;
};

}  // namespace hivt::map::internal
