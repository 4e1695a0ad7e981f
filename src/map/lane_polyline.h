// LanePolyline: a directed lane centreline (HD) or road way run (OSM) in the city frame, the unit
// both map sources hand to scene preprocessing. Its segments come from cutting each edge between
// consecutive vertices into equal pieces: one per edge for HD centrelines, as many as the 1.5 m
// spacing asks for OSM ways. Keeping only the vertices and the piece counts is what lets an OSM
// region hold a city in tens of bytes per node; the pieces are interpolated when they are read.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace hivt::map {

struct Point2 {
  double x_m = 0.0;  // city frame, east
  double y_m = 0.0;  // city frame, north
};

struct LanePolyline {
  int64_t id = 0;                     // HD: lane segment id; OSM: way id
  std::vector<Point2> points_city_m;  // the vertices
  // Pieces of the edge from points_city_m[k] to points_city_m[k + 1] (each at least 1); empty
  // means one piece per edge.
  std::vector<uint32_t> edge_pieces;
  // One flag per segment, that is per piece over all edges in order.
  std::vector<uint8_t> segment_is_intersection;
  // Index of this polyline's first segment along its source (OSM runs split at missing nodes keep
  // counting along the whole way); 0 for HD lanes.
  int first_segment_index = 0;
  bool oneway = true;  // informational: traffic only along the segments

  uint32_t PiecesOfEdge(size_t edge) const { return edge_pieces.empty() ? 1 : edge_pieces[edge]; }
  size_t NumSegments() const;
};

// Point `piece` / `pieces` of the way from a to b. piece 0 is a and piece == pieces is b, both
// exactly, so consecutive edges share their vertex bit for bit.
inline Point2 PointAlongEdge(const Point2& a, const Point2& b, uint32_t piece, uint32_t pieces) {
  if (piece == pieces) return b;
  const double t = static_cast<double>(piece) / static_cast<double>(pieces);
  return Point2{a.x_m + t * (b.x_m - a.x_m), a.y_m + t * (b.y_m - a.y_m)};
}

// Every segment end point of `polyline` in order: NumSegments() + 1 points, or the vertices as
// they are when there are fewer than two.
std::vector<Point2> SegmentPoints(const LanePolyline& polyline);

}  // namespace hivt::map
