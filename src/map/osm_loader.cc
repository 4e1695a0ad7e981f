// OSM reading: one pass over nodes and ways with a libosmium handler, then node locations are
// resolved for the road ways. libosmium's exceptions end here and become Status.
#include "map/osm_loader.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <exception>
#include <future>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <string>
#include <system_error>
#include <thread>
#include <utility>

#include <absl/strings/str_cat.h>
#include <absl/strings/string_view.h>
#include <fcntl.h>
#include <osmium/handler.hpp>
#include <osmium/index/map/flex_mem.hpp>
#include <osmium/io/any_input.hpp>  // registers every parser and decompressor
#include <osmium/io/compression.hpp>
#include <osmium/io/detail/input_format.hpp>
#include <osmium/io/detail/queue_util.hpp>
#include <osmium/io/detail/read_thread.hpp>
#include <osmium/io/file.hpp>
#include <osmium/io/header.hpp>
#include <osmium/memory/buffer.hpp>
#include <osmium/osm/location.hpp>
#include <osmium/osm/node.hpp>
#include <osmium/osm/tag.hpp>
#include <osmium/osm/way.hpp>
#include <osmium/thread/pool.hpp>
#include <osmium/visitor.hpp>
#include <protozero/exception.hpp>
#include <protozero/pbf_reader.hpp>
#include <unistd.h>

#include "common/sha256.h"
#include "common/status_macros.h"

namespace hivt::map {
namespace {

// docs/spec/osm_map.md section 2.
constexpr const char* kRoadHighways[] = {
    "motorway",      "trunk",        "primary",        "secondary",
    "tertiary",      "unclassified", "residential",    "motorway_link",
    "trunk_link",    "primary_link", "secondary_link", "tertiary_link",
    "living_street", "service",      "busway",         "road",
};
constexpr const char* kExcludedServices[] = {"parking_aisle", "driveway", "drive-through",
                                             "emergency_access"};

bool IsOneOf(const char* value, const char* const* begin, const char* const* end) {
  return value != nullptr &&
         std::any_of(begin, end, [value](const char* v) { return std::strcmp(value, v) == 0; });
}
template <size_t N>
bool IsOneOf(const char* value, const char* const (&set)[N]) {
  return IsOneOf(value, set, set + N);
}
bool Is(const char* value, const char* expected) {
  return value != nullptr && std::strcmp(value, expected) == 0;
}

// The direction of a road way, or nullopt when the way is not a road (sections 2 and 6).
std::optional<OsmDirection> RoadDirection(const osmium::TagList& tags) {
  const char* highway = tags["highway"];
  if (!IsOneOf(highway, kRoadHighways)) return std::nullopt;
  if (Is(tags["area"], "yes")) return std::nullopt;
  if (Is(highway, "service") && IsOneOf(tags["service"], kExcludedServices)) return std::nullopt;

  const char* oneway = tags["oneway"];
  if (Is(oneway, "-1") || Is(oneway, "reverse")) return OsmDirection::kReverse;
  if (Is(oneway, "yes") || Is(oneway, "true") || Is(oneway, "1")) return OsmDirection::kForward;
  // An explicit oneway=no overrides what a roundabout or a motorway implies.
  if (Is(oneway, "no")) return OsmDirection::kTwoWay;
  const char* junction = tags["junction"];
  if (Is(junction, "roundabout") || Is(junction, "circular")) return OsmDirection::kForward;
  if (Is(highway, "motorway")) return OsmDirection::kForward;
  return OsmDirection::kTwoWay;
}

// Section 7: stop signs and traffic lights, including signal-controlled crossings.
bool IsMarker(const osmium::TagList& tags) {
  const char* highway = tags["highway"];
  return Is(highway, "traffic_signals") || Is(highway, "stop") ||
         Is(tags["crossing"], "traffic_signals");
}

// Ids are signed; the index is keyed by their two's-complement bits, so a negative id (never seen
// in our files, allowed by OSM editors) cannot collide with a positive one.
uint64_t IndexKey(osmium::object_id_type id) { return static_cast<uint64_t>(id); }

using LocationIndex = osmium::index::map::FlexMem<uint64_t, osmium::Location>;

struct RawWay {
  int64_t id;
  OsmDirection direction;
  size_t first_ref;
  uint32_t num_refs;
};

// Collects locations of all nodes, the road ways' node references and the marker nodes while the
// file streams by; nothing is resolved until the whole file has been seen (Overpass order), which
// is why this is not osmium's NodeLocationsForWays: that handler resolves inside way(). Lookups use
// the index's get_noexcept(), so a missing node is counted rather than thrown (its
// ignore_errors()). Confined to the thread that calls osmium::apply.
class RoadCollector : public osmium::handler::Handler {
 public:
  explicit RoadCollector(LocationIndex& locations) : locations_(locations) {}

  void node(const osmium::Node& node) {
    ++num_nodes_;
    locations_.set(IndexKey(node.id()), node.location());
    if (!node.tags().empty() && IsMarker(node.tags()) && node.location().valid()) {
      markers_.push_back(OsmMarkerNode{node.id(), node.location().lon_without_check(),
                                       node.location().lat_without_check()});
    }
  }

  void way(const osmium::Way& way) {
    ++num_ways_;
    const std::optional<OsmDirection> direction = RoadDirection(way.tags());
    if (!direction.has_value()) return;
    const osmium::WayNodeList& nodes = way.nodes();
    ways_.push_back(
        RawWay{way.id(), *direction, refs_.size(), static_cast<uint32_t>(nodes.size())});
    for (const osmium::NodeRef& ref : nodes) refs_.push_back(ref.ref());
  }

  int64_t num_nodes() const { return num_nodes_; }
  int64_t num_ways() const { return num_ways_; }
  std::vector<RawWay>& ways() { return ways_; }
  std::vector<osmium::object_id_type>& refs() { return refs_; }
  std::vector<OsmMarkerNode>& markers() { return markers_; }

 private:
  LocationIndex& locations_;
  int64_t num_nodes_ = 0;
  int64_t num_ways_ = 0;
  std::vector<RawWay> ways_;
  std::vector<osmium::object_id_type> refs_;
  std::vector<OsmMarkerNode> markers_;
};

// Builds the network from what the collector saw: ways by id (a repeated id keeps its first
// version), each reference resolved or NaN, markers by id.
absl::StatusOr<OsmRoadNetwork> Resolve(RoadCollector& collector, LocationIndex& locations,
                                       std::string file) {
  if (collector.refs().size() > std::numeric_limits<uint32_t>::max()) {
    return absl::ResourceExhaustedError(absl::StrCat(file, ": ", collector.refs().size(),
                                                     " road way node references, more than 2^32"));
  }
  locations.sort();
  OsmRoadNetwork network;
  network.report.file = std::move(file);
  network.report.num_nodes = collector.num_nodes();
  network.report.num_ways = collector.num_ways();

  std::vector<RawWay>& raw_ways = collector.ways();
  std::stable_sort(raw_ways.begin(), raw_ways.end(),
                   [](const RawWay& a, const RawWay& b) { return a.id < b.id; });
  raw_ways.erase(std::unique(raw_ways.begin(), raw_ways.end(),
                             [](const RawWay& a, const RawWay& b) { return a.id == b.id; }),
                 raw_ways.end());

  const std::vector<osmium::object_id_type>& refs = collector.refs();
  size_t num_refs = 0;
  for (const RawWay& raw : raw_ways) num_refs += raw.num_refs;
  network.ways.reserve(raw_ways.size());
  network.way_nodes.reserve(num_refs);
  std::vector<uint64_t> kept_keys;
  kept_keys.reserve(num_refs);
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  for (const RawWay& raw : raw_ways) {
    network.ways.push_back(OsmRoadWay{
        raw.id, raw.direction, static_cast<uint32_t>(network.way_nodes.size()), raw.num_refs});
    for (size_t i = raw.first_ref; i < raw.first_ref + raw.num_refs; ++i) {
      const uint64_t key = IndexKey(refs[i]);
      const osmium::Location location = locations.get_noexcept(key);
      if (location.valid()) {
        network.way_nodes.push_back(
            OsmWayNode{location.lon_without_check(), location.lat_without_check()});
        kept_keys.push_back(key);
      } else {
        network.way_nodes.push_back(OsmWayNode{kNaN, kNaN});
        ++network.report.num_missing_node_refs;
      }
    }
  }
  std::sort(kept_keys.begin(), kept_keys.end());
  network.report.num_kept_nodes =
      std::unique(kept_keys.begin(), kept_keys.end()) - kept_keys.begin();
  network.report.num_road_ways = static_cast<int64_t>(network.ways.size());

  network.markers = std::move(collector.markers());
  std::stable_sort(network.markers.begin(), network.markers.end(),
                   [](const OsmMarkerNode& a, const OsmMarkerNode& b) { return a.id < b.id; });
  network.markers.erase(
      std::unique(network.markers.begin(), network.markers.end(),
                  [](const OsmMarkerNode& a, const OsmMarkerNode& b) { return a.id == b.id; }),
      network.markers.end());
  network.report.num_markers = static_cast<int64_t>(network.markers.size());
  return network;
}

absl::Status CheckReadable(const std::filesystem::path& file) {
  std::error_code error;
  const std::filesystem::file_status status = std::filesystem::status(file, error);
  if (error || !std::filesystem::exists(status)) {
    return absl::NotFoundError(absl::StrCat(file.string(), ": OSM file does not exist"));
  }
  if (!std::filesystem::is_regular_file(status)) {
    return absl::NotFoundError(absl::StrCat(file.string(), ": not a regular file"));
  }
  return absl::OkStatus();
}

// A PBF file is a run of (4-byte big-endian length, BlobHeader, Blob). libosmium compares a
// BlobHeader's type with strncmp(expected, nullptr, 0) when the type field is missing: undefined
// behaviour (found by fuzz/osm_pbf_fuzzer), and the blob passes as if it had the right type. Every
// BlobHeader must therefore carry a non-empty type before libosmium sees the file; the rest of
// the framing (sizes, blob contents) libosmium checks itself.
absl::Status CheckPbfBlobTypes(absl::string_view pbf, absl::string_view name) {
  size_t at = 0;
  for (int blob = 0; at + 4 <= pbf.size(); ++blob) {
    const auto byte = [&](size_t i) { return static_cast<uint32_t>(static_cast<uint8_t>(pbf[i])); };
    const uint32_t length = byte(at) << 24 | byte(at + 1) << 16 | byte(at + 2) << 8 | byte(at + 3);
    at += 4;
    if (length > 64 * 1024 || length > pbf.size() - at) break;  // libosmium reports these
    bool has_type = false;
    int64_t data_size = 0;
    try {
      protozero::pbf_reader fields(pbf.data() + at, length);
      while (fields.next()) {
        if (fields.tag() == 1 && fields.wire_type() == protozero::pbf_wire_type::length_delimited) {
          has_type = fields.get_view().size() > 0;
        } else if (fields.tag() == 3 && fields.wire_type() == protozero::pbf_wire_type::varint) {
          data_size = fields.get_int32();
        } else {
          fields.skip();
        }
      }
    } catch (const protozero::exception&) {
      break;  // not a BlobHeader: libosmium reports it
    }
    if (!has_type) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ": cannot read as OSM data: PBF blob ", blob, " has no type"));
    }
    if (data_size <= 0 || static_cast<uint64_t>(data_size) > pbf.size() - at - length) break;
    at += length + static_cast<size_t>(data_size);
  }
  return absl::OkStatus();
}

// libosmium's unit of raw input; ours are the same size.
constexpr size_t kChunkBytes = osmium::io::Decompressor::input_buffer_size;

// Raw chunks read ahead of the parser. Reading outpaces parsing, so this queue runs full: it is
// what a streamed file costs in memory, and a few chunks keep the parser fed.
constexpr size_t kRawChunksAhead = 4;

// A file's bytes in chunks, each one hashed on its way to the parser, so the digest is of exactly
// the bytes parsed while the file is never held whole. It owns the descriptor and closes it
// whatever the parser makes of the bytes (libosmium's Reader leaves the descriptor of a PBF file it
// fails to parse open, found by fuzz/osm_pbf_fuzzer: a server retrying a broken region would run
// out). read() runs on libosmium's read thread; the accessors are for after that thread ended.
class HashingFileInput final : public osmium::io::Decompressor {
 public:
  explicit HashingFileInput(int fd) : fd_(fd) {}
  ~HashingFileInput() noexcept override { close(); }

  // The next chunk; empty at the end of the file and after a read error.
  std::string read() override {
    std::string chunk(kChunkBytes, '\0');
    ssize_t length = 0;
    do {
      length = ::read(fd_, chunk.data(), chunk.size());
    } while (length < 0 && errno == EINTR);
    if (length < 0) {
      read_errno_ = errno;
      length = 0;
    }
    chunk.resize(static_cast<size_t>(length));
    hasher_.Update(chunk);
    return chunk;
  }

  void close() override {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

  int read_errno() const { return read_errno_; }
  std::string HexDigest() { return hasher_.HexDigest(); }

 private:
  int fd_;
  Sha256Hasher hasher_;
  int read_errno_ = 0;
};

// Bytes already in memory, in chunks: libosmium's own input for a buffer hands the parser one copy
// of all of them at once, and the XML parser (expat) then makes another.
class MemoryInput final : public osmium::io::Decompressor {
 public:
  explicit MemoryInput(absl::string_view bytes) : rest_(bytes) {}

  std::string read() override {
    const absl::string_view chunk = rest_.substr(0, kChunkBytes);
    rest_.remove_prefix(chunk.size());
    return std::string(chunk);
  }

  void close() override {}

 private:
  absl::string_view rest_;
};

// What osmium::io::Reader does with its input (libosmium 2.19's internals, as Reader uses them),
// for an input it does not open itself: `input` is read on one thread and parsed as `format` on
// another (PBF blobs are decoded on libosmium's pool), while `collector` sees the objects in file
// order on this one. Metadata (versions, timestamps, users) is not decoded. Throws what libosmium
// throws.
void CollectObjects(osmium::io::Decompressor& input, const osmium::io::File& format,
                    RoadCollector& collector) {
  namespace osmium_io = osmium::io::detail;
  osmium_io::future_string_queue_type raw_chunks(kRawChunksAhead, "raw_input");
  osmium_io::future_buffer_queue_type parsed_buffers(osmium_io::get_osmdata_queue_size(),
                                                     "parser_results");
  std::promise<osmium::io::Header> header;
  std::atomic<size_t> offset{0};
  osmium_io::parser_arguments arguments{
      osmium::thread::Pool::default_instance(),
      /*fd=*/-1,
      raw_chunks,
      parsed_buffers,
      header,
      &offset,
      osmium::osm_entity_bits::node | osmium::osm_entity_bits::way,
      osmium::io::read_meta::no,
      osmium::io::buffers_type::any,
      /*want_buffered_pages_removed=*/false};
  const std::unique_ptr<osmium_io::Parser> parser =
      osmium_io::ParserFactory::instance().get_creator_function(format)(arguments);
  osmium_io::ReadThreadManager reader(input, raw_chunks);
  osmium_io::queue_wrapper<osmium::memory::Buffer> parsed(parsed_buffers);
  std::thread parsing;
  try {
    parsing = std::thread([&parser] { parser->parse(); });  // reports its errors through `parsed`
    for (osmium::memory::Buffer buffer = parsed.pop(); buffer; buffer = parsed.pop()) {
      // Nested buffers first, innermost first, as Reader::read() returns them.
      while (buffer.has_nested_buffers()) osmium::apply(*buffer.get_last_nested(), collector);
      osmium::apply(buffer, collector);
    }
  } catch (...) {
    // Both threads may wait on a full queue whose other end has stopped: shut both queues down
    // (the parser then sees the end of its input) before joining.
    reader.stop();
    raw_chunks.shutdown();
    parsed.shutdown();
    if (parsing.joinable()) parsing.join();
    throw;
  }
  parsing.join();
  reader.close();
}

// The format a name's suffix selects.
absl::StatusOr<osmium::io::File> FormatOf(const std::string& name) {
  osmium::io::File format(name);
  if (format.format() == osmium::io::file_format::unknown) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": unknown OSM format (expected .osm, .osm.bz2, .osm.gz or .osm.pbf)"));
  }
  return format;
}

// Formats parsed from memory: PBF, whose blob types are checked before libosmium sees them, and
// compressed files, which libosmium decompresses from a descriptor or a buffer, not from chunks
// we hash. Both are a fraction of the size of the network they decode to.
bool IsReadWhole(const osmium::io::File& format) {
  return format.format() == osmium::io::file_format::pbf ||
         format.compression() != osmium::io::file_compression::none;
}

// osmium::io_error, xml_error, pbf_error, bzip2_error, gzip_error, std::system_error: the bytes are
// not OSM data we can read.
absl::Status CannotRead(const std::string& name, const std::exception& e) {
  return absl::InvalidArgumentError(absl::StrCat(name, ": cannot read as OSM data: ", e.what()));
}

// The network from `input`, without its digest: the caller has the bytes, or their hash.
absl::StatusOr<OsmRoadNetwork> Parse(osmium::io::Decompressor& input,
                                     const osmium::io::File& format, const std::string& name) {
  try {
    LocationIndex locations;
    RoadCollector collector(locations);
    CollectObjects(input, format, collector);
    return Resolve(collector, locations, name);
  } catch (const std::bad_alloc&) {
    return absl::ResourceExhaustedError(absl::StrCat(name, ": out of memory while reading"));
  } catch (const std::exception& e) {
    return CannotRead(name, e);
  }
}

// libosmium reads empty input as an empty map; an empty file is always a broken one.
absl::Status EmptyFileError(const std::string& name) {
  return absl::InvalidArgumentError(absl::StrCat(name, ": empty file, not OSM data"));
}

// ParseOsmRoadNetwork without the digest.
absl::StatusOr<OsmRoadNetwork> ParseBytes(absl::string_view bytes, const std::string& name) {
  if (bytes.empty()) return EmptyFileError(name);
  HIVT_ASSIGN_OR_RETURN(const osmium::io::File format, FormatOf(name));
  if (format.compression() != osmium::io::file_compression::none) {
    std::unique_ptr<osmium::io::Decompressor> decompressor;
    try {
      decompressor = osmium::io::CompressionFactory::instance().create_decompressor(
          format.compression(), bytes.data(), bytes.size());
    } catch (const std::exception& e) {
      return CannotRead(name, e);
    }
    return Parse(*decompressor, format, name);
  }
  if (format.format() == osmium::io::file_format::pbf) {
    HIVT_RETURN_IF_ERROR(CheckPbfBlobTypes(bytes, name));
  }
  MemoryInput input(bytes);
  return Parse(input, format, name);
}

absl::Status ReadError(const std::filesystem::path& file, int read_errno) {
  return absl::NotFoundError(
      absl::StrCat(file.string(), ": read failed: ", std::generic_category().message(read_errno)));
}

}  // namespace

absl::StatusOr<OsmRoadNetwork> ReadOsmRoadNetwork(const std::filesystem::path& file) {
  HIVT_RETURN_IF_ERROR(CheckReadable(file));
  const std::string name = file.string();
  HIVT_ASSIGN_OR_RETURN(const osmium::io::File format, FormatOf(name));
  // Opened once, here, and read once: the digest names exactly the bytes parsed even when the file
  // is replaced during the load.
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return absl::NotFoundError(absl::StrCat(name, ": cannot be opened for reading"));
  HashingFileInput input(fd);
  ::posix_fadvise(fd, 0, 0, POSIX_FADV_SEQUENTIAL);
  struct stat opened {};
  if (::fstat(fd, &opened) == 0 && opened.st_size == 0) return EmptyFileError(name);
  if (IsReadWhole(format)) {
    std::string bytes;
    bytes.reserve(static_cast<size_t>(std::max<off_t>(opened.st_size, 0)));
    for (std::string chunk = input.read(); !chunk.empty(); chunk = input.read()) bytes += chunk;
    input.close();
    if (input.read_errno() != 0) return ReadError(file, input.read_errno());
    absl::StatusOr<OsmRoadNetwork> network = ParseBytes(bytes, name);
    if (network.ok()) network->report.source_sha256 = input.HexDigest();
    return network;
  }
  // XML and the other text formats stream: an XML extract is many times its PBF (19 times for
  // Liechtenstein), and the reading overlaps the parsing.
  absl::StatusOr<OsmRoadNetwork> network = Parse(input, format, name);
  if (input.read_errno() != 0) return ReadError(file, input.read_errno());
  if (network.ok()) network->report.source_sha256 = input.HexDigest();
  return network;
}

absl::StatusOr<OsmRoadNetwork> ParseOsmRoadNetwork(absl::string_view bytes,
                                                   const std::string& name) {
  absl::StatusOr<OsmRoadNetwork> network = ParseBytes(bytes, name);
  if (network.ok()) network->report.source_sha256 = Sha256Hex(bytes);
  return network;
}

}  // namespace hivt::map
