#include "map/lane_polyline.h"

namespace hivt::map {

size_t LanePolyline::NumSegments() const {
  if (points_city_m.size() < 2) return 0;
  if (edge_pieces.empty()) return points_city_m.size() - 1;
  size_t segments = 0;
  for (uint32_t pieces : edge_pieces) segments += pieces;
  return segments;
}

std::vector<Point2> SegmentPoints(const LanePolyline& polyline) {
  const std::vector<Point2>& vertices = polyline.points_city_m;
  if (vertices.size() < 2) return vertices;
  std::vector<Point2> points;
  points.reserve(polyline.NumSegments() + 1);
  for (size_t e = 0; e + 1 < vertices.size(); ++e) {
    const uint32_t pieces = polyline.PiecesOfEdge(e);
    for (uint32_t k = 0; k < pieces; ++k) {
      points.push_back(PointAlongEdge(vertices[e], vertices[e + 1], k, pieces));
    }
  }
  points.push_back(vertices.back());
  return points;
}

}  // namespace hivt::map
