#include "traffic/road_graph.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <unordered_map>
#include <utility>

namespace hivt::traffic {
namespace {

double Distance(const map::Point2& a, const map::Point2& b) {
  return std::hypot(b.x_m - a.x_m, b.y_m - a.y_m);
}

// Fills arc_m and max_curvature_per_m from points_city_m, dropping repeated points first.
void FinishGeometry(RoadLane& lane) {
  std::vector<map::Point2> distinct;
  for (const map::Point2& point : lane.points_city_m) {
    if (distinct.empty() || Distance(distinct.back(), point) > 1e-6) distinct.push_back(point);
  }
  lane.points_city_m = std::move(distinct);
  lane.arc_m.assign(1, 0.0);
  for (size_t k = 1; k < lane.points_city_m.size(); ++k) {
    lane.arc_m.push_back(lane.arc_m.back() +
                         Distance(lane.points_city_m[k - 1], lane.points_city_m[k]));
  }
  lane.max_curvature_per_m = 0.0;
  for (size_t k = 1; k + 1 < lane.points_city_m.size(); ++k) {
    const map::Point2& a = lane.points_city_m[k - 1];
    const map::Point2& b = lane.points_city_m[k];
    const map::Point2& c = lane.points_city_m[k + 1];
    const double turn = std::remainder(
        std::atan2(c.y_m - b.y_m, c.x_m - b.x_m) - std::atan2(b.y_m - a.y_m, b.x_m - a.x_m),
        2.0 * M_PI);
    const double span = 0.5 * (Distance(a, b) + Distance(b, c));
    lane.max_curvature_per_m = std::max(lane.max_curvature_per_m, std::abs(turn) / span);
  }
}

double MeanHeading(const RoadLane& lane) {
  const map::Point2& a = lane.points_city_m.front();
  const map::Point2& b = lane.points_city_m.back();
  return std::atan2(b.y_m - a.y_m, b.x_m - a.x_m);
}

bool SameDirection(const RoadLane& a, const RoadLane& b) {
  return std::cos(MeanHeading(a) - MeanHeading(b)) > 0.5;
}

// The polyline `left_m` to the left of `points` (normals averaged at interior vertices).
std::vector<map::Point2> Offset(const std::vector<map::Point2>& points, double left_m) {
  std::vector<map::Point2> out(points.size());
  for (size_t k = 0; k < points.size(); ++k) {
    const map::Point2& from = points[k == 0 ? 0 : k - 1];
    const map::Point2& to = points[k + 1 == points.size() ? k : k + 1];
    const double heading = std::atan2(to.y_m - from.y_m, to.x_m - from.x_m);
    out[k] = {points[k].x_m - std::sin(heading) * left_m,
              points[k].y_m + std::cos(heading) * left_m};
  }
  return out;
}

// Vertices are shared by OSM ways bit for bit (one node, one conversion): they key junctions.
struct VertexKey {
  uint64_t x_bits = 0;
  uint64_t y_bits = 0;
  bool operator<(const VertexKey& other) const {
    return std::tie(x_bits, y_bits) < std::tie(other.x_bits, other.y_bits);
  }
  bool operator==(const VertexKey& other) const {
    return x_bits == other.x_bits && y_bits == other.y_bits;
  }
};

VertexKey KeyOf(const map::Point2& point) {
  VertexKey key;
  std::memcpy(&key.x_bits, &point.x_m, sizeof(double));
  std::memcpy(&key.y_bits, &point.y_m, sizeof(double));
  return key;
}

}  // namespace

LanePose PoseAlong(const RoadLane& lane, double arc_m, double left_m) {
  const std::vector<map::Point2>& points = lane.points_city_m;
  if (points.size() < 2) return LanePose{points.front(), 0.0};
  const size_t upper = static_cast<size_t>(
      std::upper_bound(lane.arc_m.begin(), lane.arc_m.end(), arc_m) - lane.arc_m.begin());
  const size_t k = std::clamp<size_t>(upper, 1, points.size() - 1) - 1;
  const auto segment_heading = [&points](size_t segment) {
    const map::Point2& a = points[segment];
    const map::Point2& b = points[segment + 1];
    return std::atan2(b.y_m - a.y_m, b.x_m - a.x_m);
  };
  const map::Point2& a = points[k];
  const map::Point2& b = points[k + 1];
  const double length = lane.arc_m[k + 1] - lane.arc_m[k];
  const double t = (arc_m - lane.arc_m[k]) / length;  // outside [0, 1] beyond the ends
  // The heading turns from segment to segment over the half segments either side of a vertex,
  // so that offset points and directions move without jumps at the vertices.
  const double own = segment_heading(k);
  double heading = own;
  if (t < 0.5 && k > 0 && t >= 0.0) {
    const double before = segment_heading(k - 1);
    heading = own - std::remainder(own - before, 2.0 * M_PI) * (0.5 - t);
  } else if (t > 0.5 && k + 2 < points.size() && t <= 1.0) {
    const double after = segment_heading(k + 1);
    heading = own + std::remainder(after - own, 2.0 * M_PI) * (t - 0.5);
  }
  LanePose pose;
  pose.heading_rad = heading;
  pose.position_city_m = {a.x_m + t * (b.x_m - a.x_m) - std::sin(heading) * left_m,
                          a.y_m + t * (b.y_m - a.y_m) + std::cos(heading) * left_m};
  return pose;
}

LaneProjection ProjectOnto(const RoadLane& lane, const map::Point2& point) {
  LaneProjection best;
  best.distance_m = std::numeric_limits<double>::infinity();
  for (size_t k = 0; k + 1 < lane.points_city_m.size(); ++k) {
    const map::Point2& a = lane.points_city_m[k];
    const map::Point2& b = lane.points_city_m[k + 1];
    const double dx = b.x_m - a.x_m;
    const double dy = b.y_m - a.y_m;
    const double length = std::hypot(dx, dy);
    const double along =
        std::clamp(((point.x_m - a.x_m) * dx + (point.y_m - a.y_m) * dy) / length, 0.0, length);
    const double left = (dx * (point.y_m - a.y_m) - dy * (point.x_m - a.x_m)) / length;
    const map::Point2 foot{a.x_m + along / length * dx, a.y_m + along / length * dy};
    const double distance = Distance(foot, point);
    if (distance < best.distance_m) best = {lane.arc_m[k] + along, left, distance};
  }
  return best;
}

RoadGraph RoadGraphFromHdMap(const map::HdMap& map) {
  RoadGraph graph;
  std::unordered_map<int64_t, int> index_of;
  for (size_t k = 0; k < map.lane_segments.size(); ++k) {
    const map::HdLaneSegment& segment = map.lane_segments[k];
    RoadLane lane;
    lane.source_id = segment.id;
    lane.use = segment.lane_type == map::LaneType::kBike  ? LaneUse::kBike
               : segment.lane_type == map::LaneType::kBus ? LaneUse::kBus
                                                          : LaneUse::kVehicle;
    lane.is_intersection = segment.is_intersection;
    lane.points_city_m = map.centerlines[k].points_city_m;
    const std::vector<map::Point3> left = map::ResampleBoundary(segment.left_boundary_city_m, 10);
    const std::vector<map::Point3> right = map::ResampleBoundary(segment.right_boundary_city_m, 10);
    double width_sum = 0.0;
    for (size_t p = 0; p < left.size(); ++p) {
      width_sum += std::hypot(left[p].x_m - right[p].x_m, left[p].y_m - right[p].y_m);
    }
    lane.width_m = std::clamp(width_sum / static_cast<double>(left.size()), 2.0, 6.0);
    FinishGeometry(lane);
    if (lane.points_city_m.size() < 2) continue;
    index_of[segment.id] = static_cast<int>(graph.lanes.size());
    graph.lanes.push_back(std::move(lane));
  }
  const auto lookup = [&index_of](std::optional<int64_t> id) {
    const auto found = id ? index_of.find(*id) : index_of.end();
    return found == index_of.end() ? -1 : found->second;
  };
  for (const map::HdLaneSegment& segment : map.lane_segments) {
    const int self = lookup(segment.id);
    if (self < 0) continue;
    RoadLane& lane = graph.lanes[static_cast<size_t>(self)];
    for (int64_t successor : segment.successors) {
      const int next = lookup(successor);
      if (next >= 0) lane.successors.push_back(next);
    }
    const int left = lookup(segment.left_neighbor_id);
    const int right = lookup(segment.right_neighbor_id);
    if (left >= 0 && SameDirection(lane, graph.lanes[static_cast<size_t>(left)])) {
      lane.left_neighbor = left;
    }
    if (right >= 0 && SameDirection(lane, graph.lanes[static_cast<size_t>(right)])) {
      lane.right_neighbor = right;
    }
  }
  for (RoadLane& lane : graph.lanes) {
    const bool enters_intersection = std::any_of(
        lane.successors.begin(), lane.successors.end(),
        [&graph](int next) { return graph.lanes[static_cast<size_t>(next)].is_intersection; });
    if (!lane.is_intersection && enters_intersection) lane.stop_line_arc_m = lane.length_m();
  }
  return graph;
}

RoadGraph RoadGraphFromOsm(const map::OsmLanes& lanes, const OsmGraphOptions& options) {
  // How many polylines pass through each vertex: a vertex two of them share is a junction.
  std::map<VertexKey, int> polylines_at;
  for (const map::LanePolyline& polyline : lanes.polylines) {
    std::vector<VertexKey> keys;
    for (const map::Point2& point : polyline.points_city_m) keys.push_back(KeyOf(point));
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    for (const VertexKey& key : keys) ++polylines_at[key];
  }

  // Pieces between junctions, as dense segment points with their intersection flags, the junction
  // they start and end at, and whether traffic runs both ways.
  struct Piece {
    int64_t way_id = 0;
    std::vector<map::Point2> points;
    std::vector<uint8_t> segment_flags;
    VertexKey start;
    VertexKey end;
    bool two_way = false;
  };
  std::vector<Piece> pieces;
  for (const map::LanePolyline& polyline : lanes.polylines) {
    const std::vector<map::Point2>& vertices = polyline.points_city_m;
    if (vertices.size() < 2) continue;
    Piece piece;
    const auto start_piece = [&](const map::Point2& at) {
      piece = Piece{};
      piece.way_id = polyline.id;
      piece.two_way = !polyline.oneway;
      piece.start = KeyOf(at);
      piece.points.push_back(at);
    };
    start_piece(vertices.front());
    size_t segment = 0;
    for (size_t edge = 0; edge + 1 < vertices.size(); ++edge) {
      const uint32_t count = polyline.PiecesOfEdge(edge);
      for (uint32_t p = 1; p <= count; ++p, ++segment) {
        piece.points.push_back(map::PointAlongEdge(vertices[edge], vertices[edge + 1], p, count));
        piece.segment_flags.push_back(segment < polyline.segment_is_intersection.size()
                                          ? polyline.segment_is_intersection[segment]
                                          : 0);
      }
      const bool last = edge + 2 == vertices.size();
      if (last || polylines_at[KeyOf(vertices[edge + 1])] > 1) {
        piece.end = KeyOf(vertices[edge + 1]);
        pieces.push_back(piece);
        if (!last) start_piece(vertices[edge + 1]);
      }
    }
  }

  // One lane per direction of travel; `twin` pairs the two lanes of a two-way piece so that no
  // lane continues into its own reverse (a U-turn at every node).
  RoadGraph graph;
  std::vector<int> twin;
  std::multimap<VertexKey, int> lanes_starting_at;
  std::vector<VertexKey> lane_end;
  const auto add_lane = [&](const Piece& piece, bool reversed) {
    RoadLane lane;
    lane.source_id = piece.way_id;
    lane.width_m = options.lane_width_m;
    std::vector<map::Point2> points = piece.points;
    std::vector<uint8_t> flags = piece.segment_flags;
    if (reversed) {
      std::reverse(points.begin(), points.end());
      std::reverse(flags.begin(), flags.end());
    }
    lane.points_city_m = piece.two_way ? Offset(points, -0.5 * options.lane_width_m) : points;
    FinishGeometry(lane);
    if (lane.points_city_m.size() < 2 || lane.points_city_m.size() != flags.size() + 1) {
      return -1;
    }
    lane.is_intersection = std::all_of(flags.begin(), flags.end(), [](uint8_t f) { return f; });
    for (size_t k = 1; k < flags.size(); ++k) {
      if (flags[k] && !flags[k - 1]) {
        lane.stop_line_arc_m = lane.arc_m[k];
        break;
      }
    }
    const int index = static_cast<int>(graph.lanes.size());
    lanes_starting_at.emplace(reversed ? piece.end : piece.start, index);
    lane_end.push_back(reversed ? piece.start : piece.end);
    graph.lanes.push_back(std::move(lane));
    twin.push_back(-1);
    return index;
  };
  for (const Piece& piece : pieces) {
    const int forward = add_lane(piece, false);
    if (!piece.two_way) continue;
    const int backward = add_lane(piece, true);
    if (forward >= 0 && backward >= 0) {
      twin[static_cast<size_t>(forward)] = backward;
      twin[static_cast<size_t>(backward)] = forward;
    }
  }
  for (size_t k = 0; k < graph.lanes.size(); ++k) {
    const auto [first, last] = lanes_starting_at.equal_range(lane_end[k]);
    for (auto it = first; it != last; ++it) {
      if (it->second != twin[k]) graph.lanes[k].successors.push_back(it->second);
    }
  }
  return graph;
}

}  // namespace hivt::traffic
