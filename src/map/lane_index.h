// LaneIndex: the lane segments of a set of LanePolylines (HD or OSM) in preprocessing order, with a
// uniform grid for "start point strictly within R of any query point".
//
// It keeps the polylines' vertices and per-edge piece counts, not the segments: a segment is
// interpolated when it is read, bit for bit the point the resampling defines. OSM ways cut at
// 1.5 m have about thirteen segments per node, so this is what keeps a city's region small
// (docs/performance.md, "OpenStreetMap regions").
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "map/lane_polyline.h"
#include "map/lane_source.h"

namespace hivt::map {

struct LaneIndexOptions {
  // Grid cell edge. About the query radius keeps a query at a few cells per point; the result does
  // not depend on it.
  double cell_size_m = 50.0;
  absl::Status Validate() const;
};

// Immutable after Build, so any number of threads may query one index concurrently. Owns a copy of
// the geometry: the polylines it was built from need not outlive it.
class LaneIndex final : public LaneSource {
 public:
  // An index over no segments (a map without lanes, or map source NONE).
  LaneIndex() = default;

  // Segments are ordered by polyline id, then segment index (docs/spec/preprocessing.md 7.2 / 7.4),
  // whatever the order of `polylines`. Fails on invalid options, non-finite points, a polyline
  // whose piece or flag counts do not match its edges, or two segments with the same (polyline id,
  // segment index).
  static absl::StatusOr<LaneIndex> Build(absl::Span<const LanePolyline> polylines,
                                         const LaneIndexOptions& options = {});

  // Segments are numbered 0 .. num_segments() - 1 in preprocessing order.
  int32_t num_segments() const {
    return vertex_first_segment_.empty() ? 0 : vertex_first_segment_.back();
  }

  // The segments with these numbers, which must be ascending and below num_segments().
  std::vector<LaneSegment> Segments(absl::Span<const int32_t> ascending_numbers) const;
  // All of them, for tools and tests: a city's OSM region materialises to ~50 bytes per segment.
  std::vector<LaneSegment> AllSegments() const;

  // Numbers (ascending, hence in preprocessing order) of the segments whose start point lies at
  // Euclidean distance strictly less than `radius_m` from at least one of `points_city_m`.
  std::vector<int32_t> SegmentsNear(absl::Span<const Point2> points_city_m, double radius_m) const;

  // Segments(SegmentsNear(points_city_m, radius_m)); never fails.
  absl::StatusOr<std::vector<LaneSegment>> LaneSegmentsNear(absl::Span<const Point2> points_city_m,
                                                            double radius_m) const override;

  // Heap bytes held, for memory budgets.
  size_t ApproximateBytes() const;

 private:
  struct Run {
    int64_t polyline_id;
    int32_t first_segment_index;
    uint32_t first_vertex;  // its vertices run to the next run's first_vertex
  };

  int64_t CellKey(int64_t ix, int64_t iy) const { return iy * num_cells_x_ + ix; }
  // Adds to `found` (and `seen`) the pieces of the edge from `vertex` whose start lies strictly
  // within `radius_m` of `point` and are not in `seen` yet.
  void CollectPiecesNear(uint32_t vertex, const Point2& point, double radius_m,
                         std::vector<uint64_t>& seen, std::vector<int32_t>& found) const;

  std::vector<Run> runs_;
  std::vector<Point2> vertices_;  // every run's vertices, back to back
  // Number of the first segment of the edge from each vertex, plus one past the last: the edge
  // from vertex v has vertex_first_segment_[v + 1] - vertex_first_segment_[v] pieces, none from the
  // last vertex of a run.
  std::vector<int32_t> vertex_first_segment_;
  std::vector<uint64_t> intersection_bits_;  // bit s: segment s is an intersection
  // The grid, compressed, by row-major cell key: the cell cell_keys_[c] holds the edges (by start
  // vertex) cell_vertices_[cell_begin_[c] .. cell_begin_[c + 1]) with a segment start in it.
  std::vector<int64_t> cell_keys_;
  std::vector<uint32_t> cell_begin_;
  std::vector<uint32_t> cell_vertices_;
  double cell_size_m_ = 50.0;
  double min_x_m_ = 0.0;
  double min_y_m_ = 0.0;
  int64_t num_cells_x_ = 0;
  int64_t num_cells_y_ = 0;
};

}  // namespace hivt::map
