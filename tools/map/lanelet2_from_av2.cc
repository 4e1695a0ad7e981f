#include "map/lanelet2_from_av2.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <tuple>
#include <vector>

#include <absl/status/status.h>
#include <absl/strings/ascii.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/strip.h>
#include <absl/types/span.h>

#include "common/shortest_decimal.h"
#include "common/status_macros.h"
#include "common/xml_escape.h"

namespace hivt::map_tool {
namespace {

constexpr double kTurnThresholdRad = 30.0 * M_PI / 180.0;

absl::string_view SubtypeOf(map::LaneType type) {
  switch (type) {
    case map::LaneType::kBike:
      return "bicycle_lane";
    case map::LaneType::kBus:
      return "bus_lane";
    case map::LaneType::kVehicle:
    case map::LaneType::kOther:
      break;
  }
  return "road";
}

// The distinct boundary points in first-seen order, and each lane bound as their node ids.
struct NodeTable {
  std::vector<map::Point3> points;  // node id k + 1 is points[k]
  // Ordered by (x, y, z): two points are one key exactly when their coordinates compare equal.
  std::map<std::tuple<double, double, double>, int64_t> ids;

  std::vector<int64_t> Add(absl::Span<const map::Point3> bound) {
    std::vector<int64_t> refs;
    refs.reserve(bound.size());
    for (const map::Point3& point : bound) {
      const auto [it, inserted] = ids.try_emplace({point.x_m, point.y_m, point.z_m},
                                                  static_cast<int64_t>(points.size()) + 1);
      if (inserted) points.push_back(point);
      refs.push_back(it->second);
    }
    return refs;
  }
};

void AppendWay(int64_t id, absl::Span<const int64_t> refs, std::string& out) {
  absl::StrAppend(&out, "  <way id=\"", id, "\" version=\"1\">\n");
  for (const int64_t ref : refs) absl::StrAppend(&out, "    <nd ref=\"", ref, "\"/>\n");
  absl::StrAppend(&out,
                  "    <tag k=\"type\" v=\"line_thin\"/>\n"
                  "    <tag k=\"subtype\" v=\"dashed\"/>\n"
                  "  </way>\n");
}

}  // namespace

absl::string_view TurnDirectionOfLane(const map::HdLaneSegment& lane) {
  const std::vector<map::Point2> centerline = map::LaneCenterline(
      lane.left_boundary_city_m, lane.right_boundary_city_m, map::HdMapOptions().centerline_points);
  const map::Point2& a0 = centerline[0];
  const map::Point2& a1 = centerline[1];
  const map::Point2& b0 = centerline[centerline.size() - 2];
  const map::Point2& b1 = centerline.back();
  const double ax = a1.x_m - a0.x_m, ay = a1.y_m - a0.y_m;
  const double bx = b1.x_m - b0.x_m, by = b1.y_m - b0.y_m;
  double change = std::atan2(ax * by - ay * bx, ax * bx + ay * by);
  if (change <= -M_PI) change += 2.0 * M_PI;
  if (change > kTurnThresholdRad) return "left";
  if (change < -kTurnThresholdRad) return "right";
  return "straight";
}

std::optional<std::string> CityCodeOfArchiveName(const std::filesystem::path& archive) {
  const std::string name = archive.filename().string();
  const size_t separator = name.rfind("____");
  if (separator == std::string::npos) return std::nullopt;
  absl::string_view rest = absl::string_view(name).substr(separator + 4);
  const size_t code_end = rest.find("_city_");
  if (code_end == 0 || code_end == absl::string_view::npos) return std::nullopt;
  const std::string code(rest.substr(0, code_end));
  rest.remove_prefix(code_end + 6);
  if (!absl::ConsumeSuffix(&rest, ".json") || rest.empty() ||
      !std::all_of(rest.begin(), rest.end(), absl::ascii_isdigit)) {
    return std::nullopt;
  }
  return code;
}

absl::StatusOr<Lanelet2Conversion> ConvertAv2ToLanelet2(const map::HdMap& map,
                                                        const geo::CityFrameParams& frame) {
  NodeTable nodes;
  std::vector<std::array<std::vector<int64_t>, 2>> bounds;  // per lane: left, right node ids
  bounds.reserve(map.lane_segments.size());
  for (const map::HdLaneSegment& lane : map.lane_segments) {
    if (lane.left_boundary_city_m.size() < 2 || lane.right_boundary_city_m.size() < 2) {
      return absl::InvalidArgumentError(absl::StrCat(
          "lane segment ", lane.id, ": a boundary has fewer than 2 points (Lanelet2 needs 2)"));
    }
    bounds.push_back({nodes.Add(lane.left_boundary_city_m), nodes.Add(lane.right_boundary_city_m)});
  }

  std::vector<geo::CityPoint> city(nodes.points.size());
  for (size_t i = 0; i < city.size(); ++i) city[i] = {nodes.points[i].x_m, nodes.points[i].y_m};
  std::vector<geo::LonLat> wgs84(city.size());
  HIVT_ASSIGN_OR_RETURN(std::unique_ptr<geo::CityFrame> converter, geo::CityFrame::Create(frame));
  HIVT_RETURN_IF_ERROR(converter->ToWgs84(city, absl::MakeSpan(wgs84)));

  Lanelet2Conversion conversion;
  std::string& out = conversion.osm_xml;
  out =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<osm version=\"0.6\" generator=\"hivt-map\">\n";
  const std::string city_frame_tag =
      absl::StrCat("    <tag k=\"city_frame\" v=\"", XmlEscape(frame.code), "\"/>\n");
  for (size_t i = 0; i < nodes.points.size(); ++i) {
    const map::Point3& point = nodes.points[i];
    absl::StrAppendFormat(&out, "  <node id=\"%d\" lat=\"%.10f\" lon=\"%.10f\" version=\"1\">\n",
                          i + 1, wgs84[i].lat_deg, wgs84[i].lon_deg);
    absl::StrAppend(&out, "    <tag k=\"local_x\" v=\"", ShortestDecimal(point.x_m), "\"/>\n",
                    "    <tag k=\"local_y\" v=\"", ShortestDecimal(point.y_m), "\"/>\n",
                    "    <tag k=\"ele\" v=\"", ShortestDecimal(point.z_m), "\"/>\n", city_frame_tag,
                    "  </node>\n");
  }
  for (size_t lane = 0; lane < bounds.size(); ++lane) {
    AppendWay(2 * static_cast<int64_t>(lane) + 1, bounds[lane][0], out);
    AppendWay(2 * static_cast<int64_t>(lane) + 2, bounds[lane][1], out);
  }
  for (size_t index = 0; index < map.lane_segments.size(); ++index) {
    const map::HdLaneSegment& lane = map.lane_segments[index];
    absl::StrAppend(&out, "  <relation id=\"", lane.id, "\" version=\"1\">\n",
                    "    <member type=\"way\" ref=\"", 2 * index + 1, "\" role=\"left\"/>\n",
                    "    <member type=\"way\" ref=\"", 2 * index + 2, "\" role=\"right\"/>\n",
                    "    <tag k=\"type\" v=\"lanelet\"/>\n", "    <tag k=\"subtype\" v=\"",
                    SubtypeOf(lane.lane_type), "\"/>\n", "    <tag k=\"one_way\" v=\"yes\"/>\n",
                    "    <tag k=\"location\" v=\"urban\"/>\n");
    if (lane.is_intersection) {
      absl::StrAppend(&out, "    <tag k=\"turn_direction\" v=\"", TurnDirectionOfLane(lane),
                      "\"/>\n");
      ++conversion.num_intersection_lanes;
    }
    absl::StrAppend(&out, "  </relation>\n");
  }
  absl::StrAppend(&out, "</osm>\n");
  conversion.num_lanes = static_cast<int64_t>(map.lane_segments.size());
  conversion.num_nodes = static_cast<int64_t>(nodes.points.size());
  conversion.num_ways = 2 * conversion.num_lanes;
  return conversion;
}

}  // namespace hivt::map_tool
