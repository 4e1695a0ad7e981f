// LaneIndex: the lane segments of a set of LanePolylines (HD or OSM) in preprocessing order, with a
// uniform grid over their start points for "start point strictly within R of any query point".
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "map/lane_polyline.h"

namespace hivt::map {

// One directed lane segment (preprocessing.md 7): from `start` to `end`, city frame.
struct LaneSegment {
  int64_t polyline_id = 0;  // HD: lane segment id; OSM: way id
  int segment_index = 0;    // along its source polyline (LanePolyline::first_segment_index + k)
  Point2 start_city_m;
  Point2 end_city_m;
  uint8_t is_intersection = 0;
};

struct LaneIndexOptions {
  // Grid cell edge. About the query radius keeps a query at a few cells per point; the result does
  // not depend on it.
  double cell_size_m = 50.0;
  absl::Status Validate() const;
};

// Immutable after Build, so any number of threads may query one index concurrently. Owns a copy of
// the segment geometry: the polylines it was built from need not outlive it.
class LaneIndex {
 public:
  // An index over no segments (a map without lanes, or map source NONE).
  LaneIndex() = default;

  // Segments are ordered by polyline id, then segment index (preprocessing.md 7.2 / 7.4), whatever
  // the order of `polylines`. Fails on invalid options, non-finite points, a polyline whose flag
  // count is not its segment count, or two segments with the same (polyline id, segment index).
  static absl::StatusOr<LaneIndex> Build(absl::Span<const LanePolyline> polylines,
                                         const LaneIndexOptions& options = {});

  // All segments, in preprocessing order; SegmentsNear() returns indices into this.
  absl::Span<const LaneSegment> segments() const { return segments_; }

  // Indices (ascending, hence in preprocessing order) of the segments whose start point lies at
  // Euclidean distance strictly less than `radius_m` from at least one of `points_city_m`.
  std::vector<int32_t> SegmentsNear(absl::Span<const Point2> points_city_m, double radius_m) const;

  // Heap bytes held, for memory budgets.
  size_t ApproximateBytes() const;

 private:
  struct CellEntry {
    int64_t cell_key;
    int32_t segment;
  };

  int64_t CellKey(int64_t ix, int64_t iy) const { return iy * num_cells_x_ + ix; }

  std::vector<LaneSegment> segments_;
  // Sorted by (cell_key, segment): one row of cells is one contiguous key range.
  std::vector<CellEntry> cells_;
  double cell_size_m_ = 50.0;
  double min_x_m_ = 0.0;
  double min_y_m_ = 0.0;
  int64_t num_cells_x_ = 0;
  int64_t num_cells_y_ = 0;
};

}  // namespace hivt::map
