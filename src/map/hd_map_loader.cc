#include "map/hd_map_loader.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <utility>

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <nlohmann/json.hpp>

#include "common/error_reason.h"
#include "common/status_macros.h"

namespace hivt::map {
namespace {

using Json = nlohmann::json;

// Echoed input (JSON tokens, lane keys) is capped: a status message travels in a gRPC header,
// whose size clients cap.
absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return InvalidArgument(ErrorReason::kInvalidMap, CapMessage(field), CapMessage(what));
}

// Before any DOM is built: the text's size, and its nesting depth, in one pass that skips strings
// (a DOM of 14 MB of "[" took ~1 GB and ~11 s of a thread, release build).
absl::Status CheckJsonShape(absl::string_view json, const HdMapOptions& options) {
  if (json.size() > options.max_json_bytes) {
    return Invalid("(map json)", absl::StrCat(json.size(), " bytes exceed the limit of ",
                                              options.max_json_bytes, " bytes"));
  }
  int depth = 0;
  for (size_t i = 0; i < json.size(); ++i) {
    switch (json[i]) {
      case '"':
        // To the closing quote: the next '"' after an even run of backslashes.
        for (;;) {
          const size_t quote = json.find('"', i + 1);
          if (quote == absl::string_view::npos) return absl::OkStatus();  // the parser's to report
          size_t backslashes = 0;
          while (json[quote - 1 - backslashes] == '\\') ++backslashes;
          i = quote;
          if (backslashes % 2 == 0) break;
        }
        break;
      case '[':
      case '{':
        if (++depth > options.max_json_depth) {
          return Invalid("(map json)",
                         absl::StrCat("arrays and objects nest deeper than ",
                                      options.max_json_depth, " levels (at byte ", i, ")"));
        }
        break;
      case ']':
      case '}':
        if (depth > 0) --depth;  // unbalanced text is the parser's to report
        break;
      default:
        break;
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<double> ReadCoordinate(const Json& point, const char* name, const std::string& field,
                                      bool required) {
  const auto it = point.find(name);
  if (it == point.end()) {
    if (required) return Invalid(absl::StrCat(field, ".", name), "missing");
    // A boundary without heights (2D test or converted maps) resamples in the plane.
    return 0.0;
  }
  if (!it->is_number()) return Invalid(absl::StrCat(field, ".", name), "expected a number");
  const double value = it->get<double>();
  // Any finite value within the bound is a position, subnormal ones included.
  if (!std::isfinite(value)) {
    return Invalid(absl::StrCat(field, ".", name), "not finite");
  }
  if (std::abs(value) > kMaxMapCoordinateM) {
    return Invalid(absl::StrCat(field, ".", name),
                   absl::StrCat(value, " m is beyond the city frame's bound of |", name,
                                "| <= ", kMaxMapCoordinateM, " m"));
  }
  return value;
}

absl::StatusOr<std::vector<Point3>> ReadBoundary(const Json& lane, const char* name,
                                                 const std::string& lane_field) {
  const std::string field = absl::StrCat(lane_field, ".", name);
  const auto it = lane.find(name);
  if (it == lane.end()) return Invalid(field, "missing");
  if (!it->is_array()) return Invalid(field, "expected a list of points");
  if (it->empty()) return Invalid(field, "empty");
  std::vector<Point3> points;
  points.reserve(it->size());
  for (size_t i = 0; i < it->size(); ++i) {
    const Json& point = (*it)[i];
    const std::string point_field = absl::StrCat(field, "[", i, "]");
    if (!point.is_object()) return Invalid(point_field, "expected an object {x, y, z}");
    Point3 p;
    HIVT_ASSIGN_OR_RETURN(p.x_m, ReadCoordinate(point, "x", point_field, /*required=*/true));
    HIVT_ASSIGN_OR_RETURN(p.y_m, ReadCoordinate(point, "y", point_field, /*required=*/true));
    HIVT_ASSIGN_OR_RETURN(p.z_m, ReadCoordinate(point, "z", point_field, /*required=*/false));
    points.push_back(p);
  }
  return points;
}

absl::StatusOr<std::vector<int64_t>> ReadIdList(const Json& lane, const char* name,
                                                const std::string& lane_field) {
  std::vector<int64_t> ids;
  const auto it = lane.find(name);
  if (it == lane.end() || it->is_null()) return ids;
  const std::string field = absl::StrCat(lane_field, ".", name);
  if (!it->is_array()) return Invalid(field, "expected a list of lane ids");
  for (size_t i = 0; i < it->size(); ++i) {
    if (!(*it)[i].is_number_integer()) {
      return Invalid(absl::StrCat(field, "[", i, "]"), "expected an integer lane id");
    }
    ids.push_back((*it)[i].get<int64_t>());
  }
  return ids;
}

absl::StatusOr<std::optional<int64_t>> ReadOptionalId(const Json& lane, const char* name,
                                                      const std::string& lane_field) {
  const auto it = lane.find(name);
  if (it == lane.end() || it->is_null()) return std::optional<int64_t>();
  if (!it->is_number_integer()) {
    return Invalid(absl::StrCat(lane_field, ".", name), "expected an integer lane id or null");
  }
  return std::optional<int64_t>(it->get<int64_t>());
}

LaneType LaneTypeFromName(const std::string& name) {
  if (name == "VEHICLE") return LaneType::kVehicle;
  if (name == "BIKE") return LaneType::kBike;
  if (name == "BUS") return LaneType::kBus;
  return LaneType::kOther;
}

absl::StatusOr<HdLaneSegment> ReadLaneSegment(const std::string& key, const Json& lane) {
  const std::string field = absl::StrCat("lane_segments[\"", key, "\"]");
  if (!lane.is_object()) return Invalid(field, "expected an object");
  HdLaneSegment segment;
  if (!absl::SimpleAtoi(key, &segment.id)) return Invalid(field, "key is not an integer lane id");
  if (const auto id = lane.find("id"); id != lane.end()) {
    if (!id->is_number_integer() || id->get<int64_t>() != segment.id) {
      return Invalid(absl::StrCat(field, ".id"), "differs from its key");
    }
  }
  const auto is_intersection = lane.find("is_intersection");
  if (is_intersection == lane.end() || !is_intersection->is_boolean()) {
    return Invalid(absl::StrCat(field, ".is_intersection"), "expected true or false");
  }
  segment.is_intersection = is_intersection->get<bool>();
  if (const auto lane_type = lane.find("lane_type"); lane_type != lane.end()) {
    if (!lane_type->is_string())
      return Invalid(absl::StrCat(field, ".lane_type"), "expected a string");
    segment.lane_type = LaneTypeFromName(lane_type->get<std::string>());
  }
  HIVT_ASSIGN_OR_RETURN(segment.left_boundary_city_m,
                        ReadBoundary(lane, "left_lane_boundary", field));
  HIVT_ASSIGN_OR_RETURN(segment.right_boundary_city_m,
                        ReadBoundary(lane, "right_lane_boundary", field));
  HIVT_ASSIGN_OR_RETURN(segment.successors, ReadIdList(lane, "successors", field));
  HIVT_ASSIGN_OR_RETURN(segment.predecessors, ReadIdList(lane, "predecessors", field));
  HIVT_ASSIGN_OR_RETURN(segment.left_neighbor_id, ReadOptionalId(lane, "left_neighbor_id", field));
  HIVT_ASSIGN_OR_RETURN(segment.right_neighbor_id,
                        ReadOptionalId(lane, "right_neighbor_id", field));
  return segment;
}

absl::StatusOr<HdMap> BuildHdMap(const Json& root, const HdMapOptions& options) {
  if (!root.is_object()) return Invalid("(root)", "expected an object");
  const auto lanes = root.find("lane_segments");
  if (lanes == root.end() || !lanes->is_object()) {
    return Invalid("lane_segments", "expected an object keyed by lane id");
  }
  HdMap map;
  map.lane_segments.reserve(lanes->size());
  for (const auto& [key, lane] : lanes->items()) {
    HIVT_ASSIGN_OR_RETURN(HdLaneSegment segment, ReadLaneSegment(key, lane));
    map.lane_segments.push_back(std::move(segment));
  }
  std::sort(map.lane_segments.begin(), map.lane_segments.end(),
            [](const HdLaneSegment& a, const HdLaneSegment& b) { return a.id < b.id; });
  for (size_t i = 1; i < map.lane_segments.size(); ++i) {
    if (map.lane_segments[i - 1].id == map.lane_segments[i].id) {
      return Invalid(absl::StrCat("lane_segments[\"", map.lane_segments[i].id, "\"]"),
                     "duplicate lane id");
    }
  }

  map.centerlines.reserve(map.lane_segments.size());
  for (const HdLaneSegment& segment : map.lane_segments) {
    LanePolyline centerline;
    centerline.id = segment.id;
    centerline.points_city_m = LaneCenterline(
        segment.left_boundary_city_m, segment.right_boundary_city_m, options.centerline_points);
    centerline.segment_is_intersection.assign(centerline.points_city_m.size() - 1,
                                              segment.is_intersection ? 1 : 0);
    map.centerlines.push_back(std::move(centerline));
  }
  HIVT_ASSIGN_OR_RETURN(map.index, LaneIndex::Build(map.centerlines, options.index));
  return map;
}

double Distance(const Point3& a, const Point3& b) {
  const double dx = b.x_m - a.x_m;
  const double dy = b.y_m - a.y_m;
  const double dz = b.z_m - a.z_m;
  const double squared = dx * dx + dy * dy + dz * dz;
  // Distinct points closer than ~1e-154 m would square to (nearly) zero: hypot scales instead.
  if (squared < std::numeric_limits<double>::min()) return std::hypot(dx, dy, dz);
  return std::sqrt(squared);
}

bool SamePoint(const Point3& a, const Point3& b) {
  return a.x_m == b.x_m && a.y_m == b.y_m && a.z_m == b.z_m;
}

}  // namespace

absl::Status HdMapOptions::Validate() const {
  if (centerline_points < 2) {
    return InvalidArgument(ErrorReason::kInvalidMap, "hd_map.centerline_points",
                           "must be at least 2");
  }
  if (max_json_depth < 1) {
    return InvalidArgument(ErrorReason::kInvalidMap, "hd_map.max_json_depth", "must be at least 1");
  }
  return index.Validate();
}

size_t HdMap::ApproximateBytes() const {
  size_t bytes = sizeof(*this) + lane_segments.capacity() * sizeof(HdLaneSegment) +
                 centerlines.capacity() * sizeof(LanePolyline) + index.ApproximateBytes() -
                 sizeof(LaneIndex);
  for (const HdLaneSegment& segment : lane_segments) {
    bytes += (segment.left_boundary_city_m.capacity() + segment.right_boundary_city_m.capacity()) *
                 sizeof(Point3) +
             (segment.successors.capacity() + segment.predecessors.capacity()) * sizeof(int64_t);
  }
  for (const LanePolyline& centerline : centerlines) {
    bytes += centerline.points_city_m.capacity() * sizeof(Point2) +
             centerline.segment_is_intersection.capacity();
  }
  return bytes;
}

std::vector<Point3> ResampleBoundary(absl::Span<const Point3> boundary, int num_points) {
  std::vector<Point3> distinct;
  distinct.reserve(boundary.size());
  for (const Point3& point : boundary) {
    if (distinct.empty() || !SamePoint(distinct.back(), point)) distinct.push_back(point);
  }
  if (distinct.size() == 1) return std::vector<Point3>(num_points, distinct.front());

  const size_t num_segments = distinct.size() - 1;
  std::vector<double> fraction(num_segments);  // l_j / Lambda
  double total_m = 0.0;
  for (size_t j = 0; j < num_segments; ++j) {
    fraction[j] = Distance(distinct[j], distinct[j + 1]);
    total_m += fraction[j];
  }
  // Cumulative fractions c_j as the AV2 API forms them: normalise each length, then sum.
  std::vector<double> cumulative(num_segments + 1, 0.0);
  for (size_t j = 0; j < num_segments; ++j) {
    fraction[j] /= total_m;
    cumulative[j + 1] = cumulative[j] + fraction[j];
  }

  std::vector<Point3> resampled;
  resampled.reserve(num_points);
  for (int m = 0; m < num_points; ++m) {
    const double s = static_cast<double>(m) / static_cast<double>(num_points - 1);
    // j with c_j <= s < c_{j+1}, clamped to the segments (so s = 1 uses the last one).
    const auto upper = std::upper_bound(cumulative.begin(), cumulative.end(), s);
    const size_t j = std::clamp<ptrdiff_t>(std::distance(cumulative.begin(), upper) - 1, 0,
                                           static_cast<ptrdiff_t>(num_segments) - 1);
    // A piece too short to hold a fraction of the total (below ~1e-308 of it) starts and ends
    // at the same resampled point.
    const double t = fraction[j] > 0.0 ? (s - cumulative[j]) / fraction[j] : 0.0;
    const Point3& a = distinct[j];
    const Point3& b = distinct[j + 1];
    resampled.push_back(Point3{a.x_m + t * (b.x_m - a.x_m), a.y_m + t * (b.y_m - a.y_m),
                               a.z_m + t * (b.z_m - a.z_m)});
  }
  return resampled;
}

std::vector<Point2> LaneCenterline(absl::Span<const Point3> left_boundary,
                                   absl::Span<const Point3> right_boundary, int num_points) {
  const std::vector<Point3> left = ResampleBoundary(left_boundary, num_points);
  const std::vector<Point3> right = ResampleBoundary(right_boundary, num_points);
  std::vector<Point2> centerline(num_points);
  for (int m = 0; m < num_points; ++m) {
    centerline[m] = Point2{(left[m].x_m + right[m].x_m) / 2.0, (left[m].y_m + right[m].y_m) / 2.0};
  }
  return centerline;
}

absl::StatusOr<HdMap> ParseHdMapJson(absl::string_view json, const HdMapOptions& options) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  HIVT_RETURN_IF_ERROR(CheckJsonShape(json, options));
  Json root;
  try {
    root = Json::parse(json.begin(), json.end());
  } catch (const Json::exception& e) {
    return Invalid("(map json)", e.what());
  }
  return BuildHdMap(root, options);
}

absl::StatusOr<HdMap> LoadHdMapFile(const std::filesystem::path& path,
                                    const HdMapOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat(path.string(), ": cannot open"));
  }
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  absl::StatusOr<HdMap> map = ParseHdMapJson(bytes, options);
  if (!map.ok()) {
    // Keep the reason and say which file: "invalid_map: <path>: <field>: <what>".
    return MakeError(map.status().code(), ReasonOf(map.status()),
                     absl::StrCat(path.string(), ": ", StatusDetail(map.status())));
  }
  return map;
}

}  // namespace hivt::map
