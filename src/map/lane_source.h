// LaneSource: where scene preprocessing reads a map's lane segments, whatever holds them: a
// LaneIndex over a whole region in memory, or a tiled store on disk (TiledLaneStore) that maps the
// tiles a scene touches.
#pragma once

#include <cstdint>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "map/lane_polyline.h"

namespace hivt::map {

// One directed lane segment (docs/spec/preprocessing.md 7): from `start` to `end`, city frame.
struct LaneSegment {
  int64_t polyline_id = 0;  // HD: lane segment id; OSM: way id
  int segment_index = 0;    // along its source polyline (LanePolyline::first_segment_index + k)
  Point2 start_city_m;
  Point2 end_city_m;
  uint8_t is_intersection = 0;
};

// Thread-safe: prepare threads query one source concurrently.
class LaneSource {
 public:
  virtual ~LaneSource() = default;

  // The segments whose start point lies at Euclidean distance strictly less than `radius_m` from
  // at least one of `points_city_m` (non-finite points are skipped), in preprocessing order: by
  // polyline id, then segment index. Every source gives the segments of its lanes bit for bit as
  // LaneIndex::Segments(LaneIndex::SegmentsNear(...)) over the same lanes. Fails only where
  // reading lanes can fail: a tiled store's tile that is corrupt on disk.
  virtual absl::StatusOr<std::vector<LaneSegment>> LaneSegmentsNear(
      absl::Span<const Point2> points_city_m, double radius_m) const = 0;
};

}  // namespace hivt::map
