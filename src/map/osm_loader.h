// OSM reading (libosmium): the road ways of one .osm / .osm.bz2 / .osm.gz / .osm.pbf file with
// their node locations resolved, and its marker nodes. Which ways are roads, their direction and
// the marker tags follow docs/spec/osm_map.md sections 2, 6 and 7; geometry is built in
// osm_lanes.h.
#pragma once

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

namespace hivt::map {

// Traffic direction of a road way relative to its digitisation order (docs/spec/osm_map.md section
// 6).
enum class OsmDirection : uint8_t {
  kTwoWay,   // emitted once, in digitisation order
  kForward,  // oneway=yes|true|1, junction=roundabout|circular, highway=motorway
  kReverse,  // oneway=-1|reverse: the node list is reversed before use
};

// A way's node reference after resolution. Nodes that are not in the file (an extract cut the way)
// or that carry no valid location have NaN coordinates: the way is split there.
struct OsmWayNode {
  double lon_deg = 0.0;  // WGS84
  double lat_deg = 0.0;  // WGS84
  bool present() const { return !std::isnan(lon_deg); }
};

struct OsmRoadWay {
  int64_t id = 0;
  OsmDirection direction = OsmDirection::kTwoWay;
  uint32_t first_node = 0;  // index into OsmRoadNetwork::way_nodes
  uint32_t num_nodes = 0;   // references, in digitisation order, missing ones included
};

struct OsmMarkerNode {
  int64_t id = 0;
  double lon_deg = 0.0;
  double lat_deg = 0.0;
};

// Counts for logs, metrics and the benchmark. The reader fills the first block; BuildOsmLanes the
// second (and copies the first).
struct OsmLoadReport {
  std::string file;
  std::string source_sha256;  // lower-case hex digest of exactly the bytes parsed
  int64_t num_nodes = 0;      // node objects in the file
  int64_t num_ways = 0;       // way objects in the file
  int64_t num_road_ways = 0;  // ways that are roads (docs/spec/osm_map.md section 2), distinct ids
  int64_t num_missing_node_refs = 0;  // references of road ways to nodes absent from the file
  int64_t num_kept_nodes = 0;         // distinct nodes referenced by road ways and present
  int64_t num_markers = 0;            // marker nodes (docs/spec/osm_map.md section 7)

  int64_t num_polylines = 0;  // way runs with at least two distinct positions
  int64_t num_points = 0;     // resampled points over all polylines
  int64_t num_segments = 0;
  int64_t num_intersection_segments = 0;
  int64_t resident_bytes = 0;  // estimate: heap + object bytes of the built lanes and markers
};

// The road network of one file, still in WGS84. Ways are sorted by id; markers by node id.
struct OsmRoadNetwork {
  std::vector<OsmRoadWay> ways;
  std::vector<OsmWayNode> way_nodes;  // all ways' references, back to back
  std::vector<OsmMarkerNode> markers;
  OsmLoadReport report;
};

// Reads nodes and ways (relations are skipped unread). Any object order works: Overpass writes
// ways before nodes, so locations are resolved after the whole file is read. The format follows
// the file name (.osm, .osm.bz2, .osm.gz, .osm.pbf, .pbf).
//
// Errors name the file: NotFound when it does not exist or cannot be opened, InvalidArgument when
// it does not parse as OSM (not OSM at all, truncated, corrupt compression, unknown suffix).
// Missing node references are not an error; they are counted. The file is opened and read once:
// uncompressed XML streams to the parser in 1 MiB chunks, hashed on the way; PBF and compressed
// files, a fraction of the size of what they decode to, are read whole and parsed from memory.
absl::StatusOr<OsmRoadNetwork> ReadOsmRoadNetwork(const std::filesystem::path& file);

// The same from the file's bytes; `name` selects the format by its suffix as above and names the
// input in errors and in the report.
absl::StatusOr<OsmRoadNetwork> ParseOsmRoadNetwork(absl::string_view bytes,
                                                   const std::string& name);

}  // namespace hivt::map
