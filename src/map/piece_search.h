// The arithmetic of "which pieces of an edge start strictly within R of a point", shared by
// LaneIndex and TiledLaneStore so that both give the same segments bit for bit. Internal to map/.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "map/lane_polyline.h"

namespace hivt::map::internal {

// Cell coordinate of `value` along one axis, clamped to [0, num_cells - 1] before the cast so that
// far-away query points cannot overflow the integer conversion.
inline int64_t CellCoordinate(double value_m, double min_m, double cell_size_m, int64_t num_cells) {
  const double cell = std::floor((value_m - min_m) / cell_size_m);
  if (!(cell > 0.0)) return 0;  // also catches NaN
  if (cell >= static_cast<double>(num_cells - 1)) return num_cells - 1;
  return static_cast<int64_t>(cell);
}

struct PieceRange {
  int64_t first = 0;
  int64_t last = -1;  // inclusive; empty when last < first
};

// Clamps a piece number computed in floating point into [0, max_piece] before the cast.
inline int64_t ClampPiece(double piece, int64_t max_piece) {
  if (!(piece > 0.0)) return 0;
  if (piece >= static_cast<double>(max_piece)) return max_piece;
  return static_cast<int64_t>(piece);
}

// The pieces of the edge a -> b (cut into `pieces` >= 1) that may start within `radius_m` of
// `point`: a superset of those StartsWithin accepts.
inline PieceRange CandidatePieces(const Point2& a, const Point2& b, int64_t pieces,
                                  const Point2& point, double radius_m) {
  if (pieces <= 2) return PieceRange{0, pieces - 1};
  // The starts a + t (b - a), t = k / pieces, within the circle have t in [t0, t1], the roots
  // of |a - point + t (b - a)|^2 = r^2. The radius is padded and the range widened by a piece on
  // each side: this only narrows which pieces the exact test looks at.
  const double dx = b.x_m - a.x_m;
  const double dy = b.y_m - a.y_m;
  const double fx = a.x_m - point.x_m;
  const double fy = a.y_m - point.y_m;
  const double dd = dx * dx + dy * dy;
  const double fd = fx * dx + fy * dy;
  const double padded_m = radius_m + 1e-3;
  const double discriminant = fd * fd - dd * (fx * fx + fy * fy - padded_m * padded_m);
  if (discriminant < 0.0) return PieceRange{};
  const double root = std::sqrt(discriminant);
  const double t0 = (-fd - root) / dd;
  const double t1 = (-fd + root) / dd;
  if (t1 < 0.0 || t0 > 1.0) return PieceRange{};
  const double n = static_cast<double>(pieces);
  return PieceRange{ClampPiece(std::floor(t0 * n) - 1.0, pieces - 1),
                    ClampPiece(std::ceil(t1 * n) + 1.0, pieces - 1)};
}

// The exact test (docs/spec/preprocessing.md 7.4): the start lies strictly within the radius.
inline bool StartsWithin(const Point2& start, const Point2& point, double radius_m) {
  const double ex = start.x_m - point.x_m;
  const double ey = start.y_m - point.y_m;
  return std::sqrt(ex * ex + ey * ey) < radius_m;
}

inline bool IsFinite(const Point2& p) { return std::isfinite(p.x_m) && std::isfinite(p.y_m); }

// The pieces of the edge from `vertex` whose start lies strictly within `radius_m` of `point`,
// are not in `seen` yet and that `keep(start)` admits: each is marked in `seen` and handed to
// `found(s)`, s its segment number. `vertices` and `vertex_first_segment` are a LaneIndex's (or a
// tile's) arrays: the edge from vertex v has vertex_first_segment[v + 1] - vertex_first_segment[v]
// pieces.
template <typename Keep, typename Found>
void CollectPiecesNear(const Point2* vertices, const int32_t* vertex_first_segment, uint32_t vertex,
                       const Point2& point, double radius_m, std::vector<uint64_t>& seen, Keep keep,
                       Found found) {
  const int32_t first = vertex_first_segment[vertex];
  const int64_t pieces = vertex_first_segment[vertex + 1] - first;
  if (pieces == 0) return;
  const Point2& a = vertices[vertex];
  const Point2& b = vertices[vertex + 1];
  const PieceRange range = CandidatePieces(a, b, pieces, point, radius_m);
  for (int64_t k = range.first; k <= range.last; ++k) {
    const uint32_t s = static_cast<uint32_t>(first + k);
    if ((seen[s / 64] >> (s % 64) & 1) != 0) continue;
    const Point2 start =
        PointAlongEdge(a, b, static_cast<uint32_t>(k), static_cast<uint32_t>(pieces));
    if (keep(start) && StartsWithin(start, point, radius_m)) {
      seen[s / 64] |= uint64_t{1} << (s % 64);
      found(s);
    }
  }
}

}  // namespace hivt::map::internal
