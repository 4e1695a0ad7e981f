// OSM lane features (docs/spec/osm_map.md sections 3-8): road ways -> city-frame polylines cut into
// segments of at most 1.5 m, with is_intersection per segment from the file's marker nodes.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "geo/city_frame.h"
#include "map/lane_polyline.h"
#include "map/osm_loader.h"

namespace hivt::map {

struct OsmMarker {
  int64_t node_id = 0;
  Point2 position_city_m;
};

struct OsmLaneOptions {
  // Upper bound on the resampled spacing: about the mean AV2 centerline segment
  // (docs/spec/osm_map.md section 5).
  double spacing_m = 1.5;
  // A segment start within this distance of a marker (inclusive) is an intersection (section 7).
  double marker_radius_m = 10.0;
  absl::Status Validate() const;
};

// The lanes of one OSM file in one city frame (a region). Polylines are ordered by way id, then by
// first_segment_index; a way cut by missing nodes gives one polyline per run, all with the way's
// id and segment indices that keep counting along the way. turn_direction and traffic_control are
// zero for every OSM segment (section 8), so they are not stored.
struct OsmLanes {
  std::vector<LanePolyline> polylines;
  std::vector<OsmMarker> markers;  // every marker of the file, by node id
  OsmLoadReport report;
};

// Section 5 on one run of distinct consecutive vertices: each edge of length d is cut into
// n = max(1, ceil(d / spacing_m - 1e-9)) equal pieces (LanePolyline::edge_pieces); the vertices
// stay exactly as they are.
std::vector<uint32_t> PiecesPerEdge(absl::Span<const Point2> vertices, double spacing_m);

// Converts, orients, splits, collapses, resamples and flags `network`'s ways. Fails on invalid
// options or a node PROJ cannot put into `frame` (a file far outside the frame's UTM zone).
absl::StatusOr<OsmLanes> BuildOsmLanes(const OsmRoadNetwork& network, geo::CityFrame& frame,
                                       const OsmLaneOptions& options = {});

// ReadOsmRoadNetwork(file), then BuildOsmLanes.
absl::StatusOr<OsmLanes> LoadOsmLanes(const std::filesystem::path& file, geo::CityFrame& frame,
                                      const OsmLaneOptions& options = {});

}  // namespace hivt::map
