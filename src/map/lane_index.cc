#include "map/lane_index.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <tuple>

#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"

namespace hivt::map {
namespace {

bool IsFinite(const Point2& p) { return std::isfinite(p.x_m) && std::isfinite(p.y_m); }

// Cell coordinate of `value` along one axis, clamped to [0, num_cells - 1] before the cast so that
// far-away query points cannot overflow the integer conversion.
int64_t CellCoordinate(double value_m, double min_m, double cell_size_m, int64_t num_cells) {
  const double cell = std::floor((value_m - min_m) / cell_size_m);
  if (!(cell > 0.0)) return 0;  // also catches NaN
  if (cell >= static_cast<double>(num_cells - 1)) return num_cells - 1;
  return static_cast<int64_t>(cell);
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
  LaneIndex index;
  index.cell_size_m_ = options.cell_size_m;
  for (size_t p = 0; p < polylines.size(); ++p) {
    const LanePolyline& polyline = polylines[p];
    const std::string field = absl::StrCat("polylines[", p, "] (id ", polyline.id, ")");
    const size_t num_segments =
        polyline.points_city_m.size() < 2 ? 0 : polyline.points_city_m.size() - 1;
    if (polyline.segment_is_intersection.size() != num_segments) {
      return InvalidArgument(ErrorReason::kInvalidMap, field,
                             absl::StrCat(polyline.segment_is_intersection.size(),
                                          " intersection flags for ", num_segments, " segments"));
    }
    for (const Point2& point : polyline.points_city_m) {
      if (!IsFinite(point)) {
        return InvalidArgument(ErrorReason::kInvalidMap, field, "non-finite point");
      }
    }
    for (size_t k = 0; k < num_segments; ++k) {
      LaneSegment segment;
      segment.polyline_id = polyline.id;
      segment.segment_index = polyline.first_segment_index + static_cast<int>(k);
      segment.start_city_m = polyline.points_city_m[k];
      segment.end_city_m = polyline.points_city_m[k + 1];
      segment.is_intersection = polyline.segment_is_intersection[k];
      index.segments_.push_back(segment);
    }
  }
  auto order = [](const LaneSegment& s) { return std::make_tuple(s.polyline_id, s.segment_index); };
  std::stable_sort(index.segments_.begin(), index.segments_.end(),
                   [&](const LaneSegment& a, const LaneSegment& b) { return order(a) < order(b); });
  for (size_t i = 1; i < index.segments_.size(); ++i) {
    if (order(index.segments_[i - 1]) == order(index.segments_[i])) {
      return InvalidArgument(
          ErrorReason::kInvalidMap, absl::StrCat("polyline ", index.segments_[i].polyline_id),
          absl::StrCat("segment ", index.segments_[i].segment_index, " appears twice"));
    }
  }
  if (index.segments_.empty()) return index;
  if (index.segments_.size() > static_cast<size_t>(std::numeric_limits<int32_t>::max())) {
    return InvalidArgument(ErrorReason::kInvalidMap, "polylines", "too many segments");
  }

  double max_x = -std::numeric_limits<double>::infinity();
  double max_y = max_x;
  index.min_x_m_ = std::numeric_limits<double>::infinity();
  index.min_y_m_ = index.min_x_m_;
  for (const LaneSegment& segment : index.segments_) {
    index.min_x_m_ = std::min(index.min_x_m_, segment.start_city_m.x_m);
    index.min_y_m_ = std::min(index.min_y_m_, segment.start_city_m.y_m);
    max_x = std::max(max_x, segment.start_city_m.x_m);
    max_y = std::max(max_y, segment.start_city_m.y_m);
  }
  index.num_cells_x_ =
      static_cast<int64_t>(std::floor((max_x - index.min_x_m_) / index.cell_size_m_)) + 1;
  index.num_cells_y_ =
      static_cast<int64_t>(std::floor((max_y - index.min_y_m_) / index.cell_size_m_)) + 1;
  index.cells_.reserve(index.segments_.size());
  for (size_t i = 0; i < index.segments_.size(); ++i) {
    const Point2& start = index.segments_[i].start_city_m;
    const int64_t ix =
        CellCoordinate(start.x_m, index.min_x_m_, index.cell_size_m_, index.num_cells_x_);
    const int64_t iy =
        CellCoordinate(start.y_m, index.min_y_m_, index.cell_size_m_, index.num_cells_y_);
    index.cells_.push_back(CellEntry{index.CellKey(ix, iy), static_cast<int32_t>(i)});
  }
  std::sort(index.cells_.begin(), index.cells_.end(), [](const CellEntry& a, const CellEntry& b) {
    return std::tie(a.cell_key, a.segment) < std::tie(b.cell_key, b.segment);
  });
  return index;
}

std::vector<int32_t> LaneIndex::SegmentsNear(absl::Span<const Point2> points_city_m,
                                             double radius_m) const {
  std::vector<int32_t> found;
  if (segments_.empty() || !(radius_m > 0.0)) return found;
  std::vector<bool> seen(segments_.size(), false);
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
      const int64_t key_lo = CellKey(ix_lo, iy);
      const int64_t key_hi = CellKey(ix_hi, iy);
      auto it = std::lower_bound(cells_.begin(), cells_.end(), key_lo,
                                 [](const CellEntry& e, int64_t key) { return e.cell_key < key; });
      for (; it != cells_.end() && it->cell_key <= key_hi; ++it) {
        if (seen[it->segment]) continue;
        const Point2& start = segments_[it->segment].start_city_m;
        const double dx = start.x_m - point.x_m;
        const double dy = start.y_m - point.y_m;
        if (std::sqrt(dx * dx + dy * dy) < radius_m) {
          seen[it->segment] = true;
          found.push_back(it->segment);
        }
      }
    }
  }
  std::sort(found.begin(), found.end());
  return found;
}

size_t LaneIndex::ApproximateBytes() const {
  return sizeof(*this) + segments_.capacity() * sizeof(LaneSegment) +
         cells_.capacity() * sizeof(CellEntry);
}

}  // namespace hivt::map
