#include "map/tiled_lane_store_format.h"

#include <limits>

#include <absl/strings/str_cat.h>

namespace hivt::map::internal {
namespace {

constexpr size_t kMaxStringBytes = 4096;
constexpr size_t kDirectoryEntryBytes = 40;
constexpr uint32_t kMaxCellsPerTileAxis = 1u << 16;

// A multiply-xorshift step per 8 bytes (the mixing of MurmurHash3's fmix64): about 1 ns per word.
uint64_t Mix(uint64_t h, uint64_t word) {
  h ^= word;
  h *= 0x9e3779b97f4a7c15ULL;
  h ^= h >> 29;
  return h;
}

absl::Status Corrupt(const std::string& file, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(file, ": not a valid lane store: ", what));
}

bool Positive(double value) { return value > 0.0 && std::isfinite(value); }

}  // namespace

uint64_t Checksum64(const char* bytes, size_t size) {
  uint64_t h = 0x84222325cbf29ce4ULL ^ size;
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint64_t word = 0;
    std::memcpy(&word, bytes + i, 8);
    h = Mix(h, word);
  }
  uint64_t tail = 0;
  if (size > i) std::memcpy(&tail, bytes + i, size - i);
  h = Mix(h, tail);
  h ^= h >> 32;
  return h * 0xff51afd7ed558ccdULL;
}

TileLayout LayoutOf(const TileCounts& counts) {
  auto aligned = [](size_t bytes) { return (bytes + 7) / 8 * 8; };
  TileLayout layout;
  layout.runs = TileLayout::kHeaderBytes;
  layout.vertices = layout.runs + size_t{counts.num_runs} * TileLayout::kRunBytes;
  layout.vertex_first_segment = layout.vertices + size_t{counts.num_vertices} * 16;
  layout.intersection_bits =
      aligned(layout.vertex_first_segment + (size_t{counts.num_vertices} + 1) * 4);
  layout.cell_begin = layout.intersection_bits + (size_t{counts.num_segments} + 63) / 64 * 8;
  layout.cell_entries =
      layout.cell_begin + (size_t{counts.cells_x} * counts.cells_y + 1) * sizeof(uint32_t);
  layout.total = aligned(layout.cell_entries + size_t{counts.num_cell_entries} * 4);
  return layout;
}

std::string EncodeHeader(const TiledLaneStoreInfo& info, const std::vector<TileEntry>& tiles) {
  std::string out;
  ByteWriter writer(out);
  out.append(kStoreMagic, sizeof(kStoreMagic));
  writer.Put(kStoreFormatVersion);
  writer.Put(uint32_t{0});  // header bytes, set below
  writer.Put(static_cast<uint64_t>(info.file_bytes));
  writer.PutString(info.store_version);
  writer.Put(info.built_unix_seconds);
  writer.PutString(info.name);
  writer.Put(static_cast<int32_t>(info.frame.utm_zone));
  writer.Put(uint32_t{0});
  for (double value : {info.frame.origin_lat_deg, info.frame.origin_lon_deg,
                       info.frame.origin_easting_m, info.frame.origin_northing_m, info.tile_size_m,
                       info.index.cell_size_m, info.lanes.spacing_m, info.lanes.marker_radius_m}) {
    writer.Put(value);
  }
  writer.PutString(info.source_file);
  writer.PutString(info.source_sha256);
  for (int64_t value : {info.source_bytes, info.num_kept_nodes, info.num_polylines,
                        info.num_segments, info.num_intersection_segments, info.num_markers}) {
    writer.Put(value);
  }
  for (double value : {info.bbox_city.min_x_m, info.bbox_city.min_y_m, info.bbox_city.max_x_m,
                       info.bbox_city.max_y_m, info.area.box.min_lon_deg, info.area.box.min_lat_deg,
                       info.area.box.max_lon_deg, info.area.box.max_lat_deg}) {
    writer.Put(value);
  }
  writer.Put(static_cast<uint32_t>(info.area.polygon.size()));
  for (const geo::LonLat& point : info.area.polygon) {
    writer.Put(point.lon_deg);
    writer.Put(point.lat_deg);
  }
  writer.Put(static_cast<uint32_t>(tiles.size()));
  for (const TileEntry& tile : tiles) {
    writer.Put(tile.tile_x);
    writer.Put(tile.tile_y);
    writer.Put(tile.offset);
    writer.Put(tile.bytes);
    writer.Put(tile.checksum);
    writer.Put(tile.num_segments);
    writer.Put(tile.num_vertices);
  }
  const uint32_t header_bytes = static_cast<uint32_t>(out.size() + sizeof(uint64_t));
  std::memcpy(out.data() + 12, &header_bytes, sizeof(header_bytes));
  writer.Put(Checksum64(out.data(), out.size()));
  return out;
}

absl::Status CheckFixedHeader(absl::string_view fixed, uint64_t file_bytes, const std::string& file,
                              uint32_t& header_bytes) {
  if (fixed.size() < kFixedHeaderBytes) {
    return Corrupt(file, absl::StrCat("only ", fixed.size(), " bytes"));
  }
  if (std::memcmp(fixed.data(), kStoreMagic, sizeof(kStoreMagic)) != 0) {
    return Corrupt(file, "no HVTLANES magic at its start");
  }
  ByteReader reader(fixed.substr(sizeof(kStoreMagic)));
  uint32_t version = 0;
  uint64_t recorded_file_bytes = 0;
  reader.Get(version);
  reader.Get(header_bytes);
  reader.Get(recorded_file_bytes);
  if (version != kStoreFormatVersion) {
    return absl::InvalidArgumentError(
        absl::StrCat(file, ": lane store format version ", version, ", this build reads version ",
                     kStoreFormatVersion, " (rebuild it with hivt-map build)"));
  }
  if (recorded_file_bytes != file_bytes) {
    return Corrupt(file, absl::StrCat("its header says ", recorded_file_bytes,
                                      " bytes, the file has ", file_bytes, " (truncated?)"));
  }
  if (header_bytes < kFixedHeaderBytes + sizeof(uint64_t) || header_bytes > kMaxHeaderBytes ||
      header_bytes > file_bytes) {
    return Corrupt(file, absl::StrCat("a header of ", header_bytes, " bytes"));
  }
  return absl::OkStatus();
}

absl::Status DecodeHeader(absl::string_view bytes, uint64_t file_bytes, const std::string& file,
                          TiledLaneStoreInfo& info, std::vector<TileEntry>& tiles) {
  uint32_t header_bytes = 0;
  if (absl::Status status = CheckFixedHeader(bytes, file_bytes, file, header_bytes); !status.ok()) {
    return status;
  }
  if (bytes.size() != header_bytes) return Corrupt(file, "header cut short");
  uint64_t checksum = 0;
  std::memcpy(&checksum, bytes.data() + header_bytes - sizeof(checksum), sizeof(checksum));
  if (checksum != Checksum64(bytes.data(), header_bytes - sizeof(checksum))) {
    return Corrupt(file, "header checksum mismatch");
  }
  ByteReader reader(bytes.substr(kFixedHeaderBytes, header_bytes - kFixedHeaderBytes - 8));
  info = TiledLaneStoreInfo();
  info.file = file;
  info.format_version = kStoreFormatVersion;
  info.file_bytes = static_cast<int64_t>(file_bytes);
  int32_t utm_zone = 0;
  uint32_t padding = 0;
  reader.GetString(info.store_version, 64);
  reader.Get(info.built_unix_seconds);
  reader.GetString(info.name, 256);
  reader.Get(utm_zone);
  reader.Get(padding);
  info.frame.utm_zone = utm_zone;
  for (double* value :
       {&info.frame.origin_lat_deg, &info.frame.origin_lon_deg, &info.frame.origin_easting_m,
        &info.frame.origin_northing_m, &info.tile_size_m, &info.index.cell_size_m,
        &info.lanes.spacing_m, &info.lanes.marker_radius_m}) {
    reader.Get(*value);
  }
  reader.GetString(info.source_file, kMaxStringBytes);
  reader.GetString(info.source_sha256, 128);
  for (int64_t* value : {&info.source_bytes, &info.num_kept_nodes, &info.num_polylines,
                         &info.num_segments, &info.num_intersection_segments, &info.num_markers}) {
    reader.Get(*value);
  }
  for (double* value :
       {&info.bbox_city.min_x_m, &info.bbox_city.min_y_m, &info.bbox_city.max_x_m,
        &info.bbox_city.max_y_m, &info.area.box.min_lon_deg, &info.area.box.min_lat_deg,
        &info.area.box.max_lon_deg, &info.area.box.max_lat_deg}) {
    reader.Get(*value);
  }
  uint32_t num_points = 0;
  reader.Get(num_points);
  if (num_points > kMaxPolygonPoints) {
    return Corrupt(file, absl::StrCat("a polygon of ", num_points, " points"));
  }
  info.area.polygon.resize(num_points);
  for (geo::LonLat& point : info.area.polygon) {
    reader.Get(point.lon_deg);
    reader.Get(point.lat_deg);
  }
  uint32_t num_tiles = 0;
  reader.Get(num_tiles);
  if (!reader.ok() || reader.remaining() != size_t{num_tiles} * kDirectoryEntryBytes) {
    return Corrupt(file, "header fields do not add up to its size");
  }
  if (utm_zone < 1 || utm_zone > 60) return Corrupt(file, absl::StrCat("UTM zone ", utm_zone));
  if (!std::isfinite(info.frame.origin_lat_deg) || !std::isfinite(info.frame.origin_lon_deg) ||
      !std::isfinite(info.frame.origin_easting_m) || !std::isfinite(info.frame.origin_northing_m)) {
    return Corrupt(file, "a non-finite frame origin");
  }
  if (!Positive(info.tile_size_m) || !Positive(info.index.cell_size_m) ||
      info.tile_size_m / info.index.cell_size_m >= kMaxCellsPerTileAxis) {
    return Corrupt(file, absl::StrCat("tile size ", info.tile_size_m, " m, cell size ",
                                      info.index.cell_size_m, " m"));
  }
  if (absl::Status status = info.lanes.Validate(); !status.ok()) {
    return Corrupt(file, status.message());
  }
  tiles.resize(num_tiles);
  uint64_t end_of_previous = header_bytes;
  for (uint32_t t = 0; t < num_tiles; ++t) {
    TileEntry& tile = tiles[t];
    reader.Get(tile.tile_x);
    reader.Get(tile.tile_y);
    reader.Get(tile.offset);
    reader.Get(tile.bytes);
    reader.Get(tile.checksum);
    reader.Get(tile.num_segments);
    reader.Get(tile.num_vertices);
    const std::string where = absl::StrCat("tile ", t, " (", tile.tile_x, ", ", tile.tile_y, ")");
    if (t > 0 && std::make_pair(tiles[t - 1].tile_y, tiles[t - 1].tile_x) >=
                     std::make_pair(tile.tile_y, tile.tile_x)) {
      return Corrupt(file, absl::StrCat(where, " out of order in the directory"));
    }
    if (tile.offset % 8 != 0 || tile.offset < end_of_previous || tile.offset > file_bytes ||
        tile.bytes < TileLayout::kHeaderBytes || tile.bytes > file_bytes - tile.offset) {
      return Corrupt(file, absl::StrCat(where, " at bytes [", tile.offset, ", +", tile.bytes,
                                        ") outside the file's ", file_bytes, " or overlapping"));
    }
    end_of_previous = tile.offset + tile.bytes;
  }
  info.tiles_total = num_tiles;
  return absl::OkStatus();
}

}  // namespace hivt::map::internal
