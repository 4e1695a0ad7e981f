#include "map/lane_index.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numeric>
#include <string>
#include <tuple>
#include <utility>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "map/piece_search.h"

namespace hivt::map {
namespace {

using internal::CellCoordinate;
using internal::IsFinite;

absl::Status CheckPolyline(const LanePolyline& polyline, size_t position) {
  const std::string field = absl::StrCat("polylines[", position, "] (id ", polyline.id, ")");
  const size_t num_edges =
      polyline.points_city_m.size() < 2 ? 0 : polyline.points_city_m.size() - 1;
  if (!polyline.edge_pieces.empty()) {
    if (polyline.edge_pieces.size() != num_edges) {
      return InvalidArgument(
          ErrorReason::kInvalidMap, field,
          absl::StrCat(polyline.edge_pieces.size(), " piece counts for ", num_edges, " edges"));
    }
    if (std::find(polyline.edge_pieces.begin(), polyline.edge_pieces.end(), 0u) !=
        polyline.edge_pieces.end()) {
      return InvalidArgument(ErrorReason::kInvalidMap, field, "an edge of zero pieces");
    }
  }
  const size_t num_segments = polyline.NumSegments();
  if (polyline.segment_is_intersection.size() != num_segments) {
    return InvalidArgument(ErrorReason::kInvalidMap, field,
                           absl::StrCat(polyline.segment_is_intersection.size(),
                                        " intersection flags for ", num_segments, " segments"));
  }
  for (const Point2& point : polyline.points_city_m) {
    if (!IsFinite(point))
      return InvalidArgument(ErrorReason::kInvalidMap, field, "non-finite point");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status LaneIndexOptions::Validate() const {
  if (!(cell_size_m > 0.0) || !std::isfinite(cell_size_m)) {
    return InvalidArgument(ErrorReason::kInvalidMap, "lane_index.cell_size_m",
                           "must be positive and finite");
  }
  return absl::OkStatus();
}

absl::StatusOr<LaneIndex> LaneIndex::Build(absl::Span<const LanePolyline> polylines,
                                           const LaneIndexOptions& options) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  std::vector<size_t> order;
  int64_t total_segments = 0;
  size_t total_vertices = 0;
  for (size_t p = 0; p < polylines.size(); ++p) {
    HIVT_RETURN_IF_ERROR(CheckPolyline(polylines[p], p));
    if (polylines[p].points_city_m.size() < 2) continue;
    order.push_back(p);
    total_segments += static_cast<int64_t>(polylines[p].NumSegments());
    total_vertices += polylines[p].points_city_m.size();
  }
  if (total_segments > std::numeric_limits<int32_t>::max() ||
      total_vertices > std::numeric_limits<uint32_t>::max() - 1) {
    return InvalidArgument(ErrorReason::kInvalidMap, "polylines", "too many segments");
  }
  auto key = [&](size_t p) {
    return std::make_tuple(polylines[p].id, polylines[p].first_segment_index);
  };
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return key(a) < key(b); });
  for (size_t i = 1; i < order.size(); ++i) {
    const LanePolyline& before = polylines[order[i - 1]];
    const LanePolyline& after = polylines[order[i]];
    if (before.id == after.id && static_cast<int64_t>(before.first_segment_index) +
                                         static_cast<int64_t>(before.NumSegments()) >
                                     after.first_segment_index) {
      return InvalidArgument(ErrorReason::kInvalidMap, absl::StrCat("polyline ", after.id),
                             absl::StrCat("segment ", after.first_segment_index, " appears twice"));
    }
  }

  LaneIndex index;
  index.cell_size_m_ = options.cell_size_m;
  index.runs_.reserve(order.size());
  index.vertices_.reserve(total_vertices);
  index.vertex_first_segment_.reserve(total_vertices + 1);
  index.intersection_bits_.assign((static_cast<size_t>(total_segments) + 63) / 64, 0);
  int32_t next_segment = 0;
  for (size_t p : order) {
    const LanePolyline& polyline = polylines[p];
    index.runs_.push_back(Run{polyline.id, polyline.first_segment_index,
                              static_cast<uint32_t>(index.vertices_.size())});
    for (size_t k = 0; k < polyline.segment_is_intersection.size(); ++k) {
      if (polyline.segment_is_intersection[k] != 0) {
        const size_t s = static_cast<size_t>(next_segment) + k;
        index.intersection_bits_[s / 64] |= uint64_t{1} << (s % 64);
      }
    }
    for (size_t v = 0; v < polyline.points_city_m.size(); ++v) {
      index.vertices_.push_back(polyline.points_city_m[v]);
      index.vertex_first_segment_.push_back(next_segment);
      if (v + 1 < polyline.points_city_m.size()) {
        next_segment += static_cast<int32_t>(polyline.PiecesOfEdge(v));
      }
    }
  }
  if (index.vertices_.empty()) return LaneIndex();
  index.vertex_first_segment_.push_back(next_segment);

  // Segment starts lie on the edges, so the vertices' bounding box holds them all.
  double max_x = -std::numeric_limits<double>::infinity();
  double max_y = max_x;
  index.min_x_m_ = std::numeric_limits<double>::infinity();
  index.min_y_m_ = index.min_x_m_;
  for (const Point2& vertex : index.vertices_) {
    index.min_x_m_ = std::min(index.min_x_m_, vertex.x_m);
    index.min_y_m_ = std::min(index.min_y_m_, vertex.y_m);
    max_x = std::max(max_x, vertex.x_m);
    max_y = std::max(max_y, vertex.y_m);
  }
  // Finite but absurd coordinates (found by fuzz/hd_map_json_fuzzer: 2e89 m) would overflow the
  // cell arithmetic; 2^30 cells per axis is 50 000 km at the default cell size.
  constexpr double kMaxCellsPerAxis = 1 << 30;
  const double span_cells =
      std::max(max_x - index.min_x_m_, max_y - index.min_y_m_) / index.cell_size_m_;
  if (!(span_cells < kMaxCellsPerAxis)) {
    return InvalidArgument(
        ErrorReason::kInvalidMap, "polylines",
        absl::StrCat("lanes span ", span_cells * index.cell_size_m_, " m, more than any map can"));
  }
  index.num_cells_x_ =
      static_cast<int64_t>(std::floor((max_x - index.min_x_m_) / index.cell_size_m_)) + 1;
  index.num_cells_y_ =
      static_cast<int64_t>(std::floor((max_y - index.min_y_m_) / index.cell_size_m_)) + 1;

  // Every cell an edge's segment starts fall in. A straight edge crosses each cell in one stretch,
  // so comparing with the previous piece's cell is enough to list each (cell, edge) once.
  std::vector<std::pair<int64_t, uint32_t>> entries;
  entries.reserve(index.vertices_.size());
  for (uint32_t v = 0; v + 1 < index.vertices_.size(); ++v) {
    const uint32_t pieces =
        static_cast<uint32_t>(index.vertex_first_segment_[v + 1] - index.vertex_first_segment_[v]);
    int64_t previous_key = -1;
    for (uint32_t k = 0; k < pieces; ++k) {
      const Point2 start = PointAlongEdge(index.vertices_[v], index.vertices_[v + 1], k, pieces);
      const int64_t cell_key = index.CellKey(
          CellCoordinate(start.x_m, index.min_x_m_, index.cell_size_m_, index.num_cells_x_),
          CellCoordinate(start.y_m, index.min_y_m_, index.cell_size_m_, index.num_cells_y_));
      if (cell_key != previous_key) entries.emplace_back(cell_key, v);
      previous_key = cell_key;
    }
  }
  std::sort(entries.begin(), entries.end());
  index.cell_vertices_.reserve(entries.size());
  for (size_t i = 0; i < entries.size(); ++i) {
    if (i == 0 || entries[i].first != entries[i - 1].first) {
      index.cell_keys_.push_back(entries[i].first);
      index.cell_begin_.push_back(static_cast<uint32_t>(i));
    }
    index.cell_vertices_.push_back(entries[i].second);
  }
  index.cell_begin_.push_back(static_cast<uint32_t>(entries.size()));
  index.cell_keys_.shrink_to_fit();
  index.cell_begin_.shrink_to_fit();
  return index;
}

void LaneIndex::CollectPiecesNear(uint32_t vertex, const Point2& point, double radius_m,
                                  std::vector<uint64_t>& seen, std::vector<int32_t>& found) const {
  internal::CollectPiecesNear(
      vertices_.data(), vertex_first_segment_.data(), vertex, point, radius_m, seen,
      [](const Point2&) { return true; },
      [&found](uint32_t s) { found.push_back(static_cast<int32_t>(s)); });
}

std::vector<int32_t> LaneIndex::SegmentsNear(absl::Span<const Point2> points_city_m,
                                             double radius_m) const {
  std::vector<int32_t> found;
  if (num_segments() == 0 || !(radius_m > 0.0)) return found;
  std::vector<uint64_t> seen((static_cast<size_t>(num_segments()) + 63) / 64, 0);
  for (const Point2& point : points_city_m) {
    if (!IsFinite(point)) continue;
    const int64_t ix_lo =
        CellCoordinate(point.x_m - radius_m, min_x_m_, cell_size_m_, num_cells_x_);
    const int64_t ix_hi =
        CellCoordinate(point.x_m + radius_m, min_x_m_, cell_size_m_, num_cells_x_);
    const int64_t iy_lo =
        CellCoordinate(point.y_m - radius_m, min_y_m_, cell_size_m_, num_cells_y_);
    const int64_t iy_hi =
        CellCoordinate(point.y_m + radius_m, min_y_m_, cell_size_m_, num_cells_y_);
    for (int64_t iy = iy_lo; iy <= iy_hi; ++iy) {
      const int64_t key_hi = CellKey(ix_hi, iy);
      auto cell = std::lower_bound(cell_keys_.begin(), cell_keys_.end(), CellKey(ix_lo, iy));
      for (; cell != cell_keys_.end() && *cell <= key_hi; ++cell) {
        const size_t c = static_cast<size_t>(cell - cell_keys_.begin());
        for (uint32_t e = cell_begin_[c]; e < cell_begin_[c + 1]; ++e) {
          CollectPiecesNear(cell_vertices_[e], point, radius_m, seen, found);
        }
      }
    }
  }
  std::sort(found.begin(), found.end());
  return found;
}

std::vector<LaneSegment> LaneIndex::Segments(absl::Span<const int32_t> ascending_numbers) const {
  std::vector<LaneSegment> segments;
  segments.reserve(ascending_numbers.size());
  // Both cursors only move forward, so a sorted batch costs one pass, not a search per segment.
  size_t vertex = 0;
  size_t run = 0;
  for (int32_t s : ascending_numbers) {
    vertex = static_cast<size_t>(std::upper_bound(vertex_first_segment_.begin() +
                                                      static_cast<std::ptrdiff_t>(vertex),
                                                  vertex_first_segment_.end(), s) -
                                 vertex_first_segment_.begin()) -
             1;
    run = static_cast<size_t>(
              std::upper_bound(runs_.begin() + static_cast<std::ptrdiff_t>(run), runs_.end(),
                               vertex, [](size_t v, const Run& r) { return v < r.first_vertex; }) -
              runs_.begin()) -
          1;
    const uint32_t piece = static_cast<uint32_t>(s - vertex_first_segment_[vertex]);
    const uint32_t pieces =
        static_cast<uint32_t>(vertex_first_segment_[vertex + 1] - vertex_first_segment_[vertex]);
    const Point2& a = vertices_[vertex];
    const Point2& b = vertices_[vertex + 1];
    LaneSegment segment;
    segment.polyline_id = runs_[run].polyline_id;
    segment.segment_index =
        runs_[run].first_segment_index + (s - vertex_first_segment_[runs_[run].first_vertex]);
    segment.start_city_m = PointAlongEdge(a, b, piece, pieces);
    segment.end_city_m = PointAlongEdge(a, b, piece + 1, pieces);
    segment.is_intersection = static_cast<uint8_t>(intersection_bits_[s / 64] >> (s % 64) & 1);
    segments.push_back(segment);
  }
  return segments;
}

absl::StatusOr<std::vector<LaneSegment>> LaneIndex::LaneSegmentsNear(
    absl::Span<const Point2> points_city_m, double radius_m) const {
  return Segments(SegmentsNear(points_city_m, radius_m));
}

std::vector<LaneSegment> LaneIndex::AllSegments() const {
  std::vector<int32_t> every(static_cast<size_t>(num_segments()));
  std::iota(every.begin(), every.end(), 0);
  return Segments(every);
}

size_t LaneIndex::ApproximateBytes() const {
  return sizeof(*this) + runs_.capacity() * sizeof(Run) + vertices_.capacity() * sizeof(Point2) +
         vertex_first_segment_.capacity() * sizeof(int32_t) +
         intersection_bits_.capacity() * sizeof(uint64_t) +
         cell_keys_.capacity() * sizeof(int64_t) + cell_begin_.capacity() * sizeof(uint32_t) +
         cell_vertices_.capacity() * sizeof(uint32_t);
}

}  // namespace hivt::map
