// LanePolyline: a directed lane centreline (HD) or road way run (OSM) in the city frame, the unit
// both map sources hand to scene preprocessing. Segment k runs from points[k] to points[k + 1].
#pragma once

#include <cstdint>
#include <vector>

namespace hivt::map {

struct Point2 {
  double x_m = 0.0;  // city frame, east
  double y_m = 0.0;  // city frame, north
};

struct LanePolyline {
  int64_t id = 0;  // HD: lane segment id; OSM: way id
  std::vector<Point2> points_city_m;
  // One flag per segment (points_city_m.size() - 1 entries).
  std::vector<uint8_t> segment_is_intersection;
  // Index of this polyline's first segment along its source (OSM runs split at missing nodes keep
  // counting along the whole way); 0 for HD lanes.
  int first_segment_index = 0;
  bool oneway = true;  // informational: traffic only along the segments
};

}  // namespace hivt::map
