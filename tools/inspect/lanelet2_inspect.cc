#include "inspect/lanelet2_inspect.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include <absl/status/status.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_join.h>
#include <absl/strings/string_view.h>

#include "common/error_reason.h"
#include "common/xml_escape.h"
#include "geo/city_frame.h"
#include "inspect/scene_source.h"
#include "inspect/scene_svg.h"
#include "map/lanelet2_map.h"
#include "scene/frame.h"
#include "scene/scene_input.h"

namespace hivt::inspect {
namespace {

constexpr const char* kBoundColour = "#a0a0a0";
constexpr const char* kDroppedBoundColour = "#c4c4c4";
constexpr const char* kDroppedDash = "3 3";
constexpr const char* kCentrelineColour = "#1f77b4";
constexpr const char* kIntersectionColour = "#ff7f0e";
constexpr const char* kCrosswalkColour = "#9467bd";
constexpr int kLegendPx = 190;
constexpr double kArrowPx = 4.0;

absl::StatusOr<std::string> ReadMapFile(const std::filesystem::path& file) {
  std::error_code error;
  std::ifstream in(file, std::ios::binary);
  if (!std::filesystem::is_regular_file(file, error) || !in) {
    return MakeError(absl::StatusCode::kNotFound, ErrorReason::kMapUnavailable,
                     absl::StrCat(file.string(), ": cannot read the Lanelet2 map"));
  }
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// A Lanelet2 file's bytes read alone, in the frame its nodes declare.
absl::StatusOr<map::Lanelet2Map> ParseInOwnFrame(const std::filesystem::path& file,
                                                 const std::string& bytes) {
  absl::StatusOr<map::Lanelet2Map> map =
      map::ParseLanelet2MapInOwnFrame(bytes, InspectLanelet2Options());
  if (!map.ok()) {
    // Worded as LoadLanelet2File words the parser's errors.
    return MakeError(map.status().code(), ReasonOf(map.status()),
                     absl::StrCat(file.string(), ": ", StatusDetail(map.status())));
  }
  return map;
}

// The bounds of every lanelet, kept or not: the map parsed again taking each subtype it holds as
// lanes, since a Lanelet2Map keeps the bounds of its kept lanelets only (in their HdLaneSegment).
absl::StatusOr<map::Lanelet2Map> ParseEveryLanelet(const std::string& bytes,
                                                   const map::Lanelet2Map& lanelet2) {
  map::Lanelet2Options options = InspectLanelet2Options();
  options.lane_subtypes.clear();
  for (const auto& [subtype, count] : lanelet2.report.lanelets_by_subtype) {
    options.lane_subtypes.push_back(subtype);
  }
  return map::ParseLanelet2Map(bytes, lanelet2.frame, options);
}

// A CSV cell, quoted (RFC 4180) when it holds a comma, quote or line break, as a tag value may.
std::string CsvCell(absl::string_view text) {
  if (text.find_first_of(",\"\r\n") == absl::string_view::npos) return std::string(text);
  std::string quoted = "\"";
  for (char c : text) {
    if (c == '"') quoted += '"';
    quoted += c;
  }
  return quoted + "\"";
}

std::string LaneletsCsv(const map::Lanelet2Map& lanelet2) {
  std::string csv =
      "id,subtype,turn_direction,one_way,kept,is_intersection,intersection_rule,traffic_control,"
      "regulatory_elements,length_m,pieces,opposite_lane_id\n";
  for (const map::LaneletInfo& lanelet : lanelet2.lanelets) {
    absl::StrAppend(&csv, lanelet.id, ",", CsvCell(lanelet.subtype), ",",
                    CsvCell(lanelet.turn_direction), ",", lanelet.one_way ? 1 : 0, ",",
                    lanelet.kept ? 1 : 0, ",", lanelet.is_intersection ? 1 : 0, ",",
                    map::IntersectionRuleName(lanelet.intersection_rule), ",",
                    CsvCell(absl::StrJoin(lanelet.traffic_control, ";")), ",",
                    absl::StrJoin(lanelet.regulatory_elements, ";"), ",",
                    absl::StrFormat("%.3f", lanelet.length_m), ",", lanelet.pieces, ",",
                    lanelet.opposite_lane_id, "\n");
  }
  return csv;
}

// City frame -> the drawing's frame: the scene frame with a scene, else the city frame itself.
class DrawingFrame {
 public:
  explicit DrawingFrame(const LoadedScene* scene) {
    if (scene != nullptr) {
      const scene::SceneMeta& meta = scene->encoded.meta;
      scene_frame_.emplace(meta.origin_x_city_m, meta.origin_y_city_m, meta.theta_rad);
    }
  }
  scene::Vec2 operator()(double x_city_m, double y_city_m) const {
    return scene_frame_ ? scene_frame_->ToScene(x_city_m, y_city_m)
                        : scene::Vec2{x_city_m, y_city_m};
  }

 private:
  std::optional<scene::SceneFrame> scene_frame_;
};

template <typename Point>
std::string PathOf(const std::vector<Point>& points, const DrawingFrame& frame,
                   const SvgView& view) {
  std::string path;
  for (const Point& point : points) {
    const scene::Vec2 p = frame(point.x_m, point.y_m);
    absl::StrAppend(&path, path.empty() ? "M" : " L", view.P(p.x, p.y));
  }
  return path;
}

// A chevron at the middle of the centreline's middle edge, pointing along it.
std::string ArrowOf(const map::LanePolyline& centreline, const DrawingFrame& frame,
                    const SvgView& view) {
  const std::vector<map::Point2>& points = centreline.points_city_m;
  if (points.size() < 2) return "";
  const size_t k = (points.size() - 2) / 2;
  const scene::Vec2 a = frame(points[k].x_m, points[k].y_m);
  const scene::Vec2 b = frame(points[k + 1].x_m, points[k + 1].y_m);
  const double ax = view.X(a.x), ay = view.Y(a.y), bx = view.X(b.x), by = view.Y(b.y);
  const double length = std::hypot(bx - ax, by - ay);
  if (!(length > 0.0)) return "";
  // No bigger than a quarter of the lane, so that short lanes drawn small stay readable.
  const double size = std::min(kArrowPx, length * static_cast<double>(points.size() - 1) / 8);
  const double ux = (bx - ax) / length, uy = (by - ay) / length;
  const double tip_x = (ax + bx) / 2 + ux * size, tip_y = (ay + by) / 2 + uy * size;
  const double back_x = tip_x - 2 * size * ux, back_y = tip_y - 2 * size * uy;
  return absl::StrFormat("M%.1f,%.1f L%.1f,%.1f L%.1f,%.1f", back_x - uy * size, back_y + ux * size,
                         tip_x, tip_y, back_x + uy * size, back_y - ux * size);
}

std::string FrameText(const geo::CityFrameParams& frame) {
  return absl::StrFormat("%s (UTM zone %d, origin %.6f, %.6f)", frame.code, frame.utm_zone,
                         frame.origin_lat_deg, frame.origin_lon_deg);
}

// `bounds` holds the HdLaneSegment (with its bounds) of every lanelet drawn: all of them when the
// every-subtype read worked, else the kept ones.
std::string RenderLanelet2Svg(const map::Lanelet2Map& lanelet2, const map::HdMap& bounds,
                              const LoadedScene* scene, const Lanelet2InspectOptions& options) {
  const DrawingFrame frame(scene);
  std::map<int64_t, const map::HdLaneSegment*> bounds_by_id;
  for (const map::HdLaneSegment& segment : bounds.lane_segments) {
    bounds_by_id[segment.id] = &segment;
  }
  std::map<int64_t, const map::LaneletInfo*> lanelet_by_id;
  for (const map::LaneletInfo& lanelet : lanelet2.lanelets) lanelet_by_id[lanelet.id] = &lanelet;

  SvgExtent extent;
  auto add_all = [&](const std::vector<map::Point3>& points) {
    for (const map::Point3& point : points) {
      const scene::Vec2 p = frame(point.x_m, point.y_m);
      extent.Add(p.x, p.y);
    }
  };
  for (const auto& [id, segment] : bounds_by_id) {
    add_all(segment->left_boundary_city_m);
    add_all(segment->right_boundary_city_m);
  }
  if (scene != nullptr) AddNodeHistories(scene->encoded, &extent);
  extent.Pad(options.margin_m);
  const SvgView view = FitView(extent, options.width_px);
  const int height = HeightPx(extent, view);

  std::string svg = OpenSvg(options.width_px, height, kLegendPx);
  // Crosswalks: the area between their bounds, faintly.
  absl::StrAppendFormat(&svg, "<g fill=\"%s\" fill-opacity=\"0.15\" stroke=\"none\">\n",
                        kCrosswalkColour);
  for (const map::LaneletInfo& lanelet : lanelet2.lanelets) {
    const auto found = bounds_by_id.find(lanelet.id);
    if (lanelet.subtype != "crosswalk" || found == bounds_by_id.end()) continue;
    std::vector<map::Point3> outline = found->second->left_boundary_city_m;
    outline.insert(outline.end(), found->second->right_boundary_city_m.rbegin(),
                   found->second->right_boundary_city_m.rend());
    absl::StrAppendFormat(&svg, "<path d=\"%s Z\"><title>crosswalk %d</title></path>\n",
                          PathOf(outline, frame, view), lanelet.id);
  }
  absl::StrAppend(&svg, "</g>\n");
  // Bounds: kept lanelets' solid, dropped ones' dashed and lighter.
  for (const bool kept : {false, true}) {
    absl::StrAppendFormat(&svg, "<g fill=\"none\" stroke=\"%s\" stroke-width=\"0.8\"%s>\n",
                          kept ? kBoundColour : kDroppedBoundColour,
                          kept ? "" : absl::StrFormat(" stroke-dasharray=\"%s\"", kDroppedDash));
    for (const map::LaneletInfo& lanelet : lanelet2.lanelets) {
      const auto found = bounds_by_id.find(lanelet.id);
      if (lanelet.kept != kept || found == bounds_by_id.end()) continue;
      absl::StrAppendFormat(&svg, "<path d=\"%s\"/><path d=\"%s\"/>\n",
                            PathOf(found->second->left_boundary_city_m, frame, view),
                            PathOf(found->second->right_boundary_city_m, frame, view));
    }
    absl::StrAppend(&svg, "</g>\n");
  }
  // Kept lanes' centrelines (every piece, both directions of a two-way lanelet) with an arrow.
  for (const bool intersection : {false, true}) {
    absl::StrAppendFormat(&svg, "<g fill=\"none\" stroke=\"%s\" stroke-width=\"%s\">\n",
                          intersection ? kIntersectionColour : kCentrelineColour,
                          intersection ? "1.8" : "1.3");
    for (const map::LanePolyline& centreline : lanelet2.lanes.centerlines) {
      const auto found = lanelet_by_id.find(std::abs(centreline.id));
      const bool is_intersection = found != lanelet_by_id.end() && found->second->is_intersection;
      if (is_intersection != intersection) continue;
      absl::StrAppendFormat(&svg, "<path d=\"%s\"><title>lane %d</title></path>\n",
                            PathOf(centreline.points_city_m, frame, view), centreline.id);
      const std::string arrow = ArrowOf(centreline, frame, view);
      if (!arrow.empty()) absl::StrAppendFormat(&svg, "<path d=\"%s\"/>\n", arrow);
    }
    absl::StrAppend(&svg, "</g>\n");
  }
  std::set<int> classes;
  if (scene != nullptr) classes = AppendSceneNodes(scene->encoded, view, false, &svg);
  CloseSvgDrawing(&svg);

  AppendScaleBar(view, height, &svg);
  const map::Lanelet2Report& report = lanelet2.report;
  absl::StrAppendFormat(
      &svg,
      "<text x=\"10\" y=\"20\" font-size=\"15\" font-weight=\"bold\">%s</text>\n"
      "<text x=\"10\" y=\"38\">%d lanelets, %d kept as %d lanes (%d at intersections); %s</text>\n",
      XmlEscape(options.map_file.filename().string()), report.num_lanelets, report.num_kept,
      lanelet2.lanes.lane_segments.size(), report.num_intersection,
      XmlEscape(scene != nullptr ? absl::StrCat("scene ", scene->encoded.meta.scene_id,
                                                " in its frame (reference heading to the right)")
                                 : absl::StrCat("city frame ", FrameText(lanelet2.frame))));
  int y = 60;
  const int x = options.width_px + 10;
  AppendLineLegend(kBoundColour, 0.8, "lanelet bound", x, &y, &svg);
  AppendLineLegend(kDroppedBoundColour, 0.8, "dropped lanelet", x, &y, &svg, kDroppedDash);
  AppendLineLegend(kCentrelineColour, 1.3, "lane centreline", x, &y, &svg);
  AppendLineLegend(kIntersectionColour, 1.8, "intersection lane", x, &y, &svg);
  absl::StrAppendFormat(&svg,
                        "<rect x=\"%d\" y=\"%d\" width=\"22\" height=\"12\" fill=\"%s\" "
                        "fill-opacity=\"0.15\"/><text x=\"%d\" y=\"%d\">crosswalk</text>\n",
                        x, y - 6, kCrosswalkColour, x + 28, y + 4);
  y += 28;
  if (scene != nullptr) AppendNodeLegend(classes, x, &y, &svg);
  absl::StrAppend(&svg, "</svg>\n");
  return svg;
}

std::vector<std::string> ReportFacts(const map::Lanelet2Map& lanelet2, bool scene_frame) {
  const map::Lanelet2Report& report = lanelet2.report;
  std::vector<std::string> by_subtype;
  for (const auto& [subtype, count] : report.lanelets_by_subtype) {
    by_subtype.push_back(absl::StrCat(subtype, " ", count));
  }
  return {
      absl::StrCat("frame ", FrameText(lanelet2.frame),
                   scene_frame ? ": the scene's city" : ": the map's own"),
      absl::StrCat(report.num_nodes, " nodes, ", report.num_ways, " ways, ", report.num_relations,
                   " relations: ", report.num_lanelets, " lanelets, ",
                   report.num_regulatory_elements, " regulatory elements"),
      absl::StrCat("lanelets by subtype: ", absl::StrJoin(by_subtype, ", ")),
      absl::StrCat(report.num_kept, " kept (", report.num_two_way, " two-way, ", report.num_cut,
                   " cut into pieces), ", report.num_intersection, " intersection lanes, ",
                   lanelet2.lanes.lane_segments.size(), " lanes"),
      absl::StrCat("kept lanes' nodes: ", report.nodes_from_local_xy, " from local_x/local_y, ",
                   report.nodes_from_lat_lon, " from lat/lon, ", report.nodes_with_ele,
                   " with ele"),
      report.meta_map_version.empty()
          ? std::string("no MetaInfo")
          : absl::StrCat("MetaInfo: format_version ", report.meta_format_version, ", map_version ",
                         report.meta_map_version),
  };
}

}  // namespace

absl::StatusOr<WriteSummary> InspectLanelet2(const Lanelet2InspectOptions& options,
                                             const std::filesystem::path& out_dir) {
  absl::StatusOr<std::string> bytes = ReadMapFile(options.map_file);
  if (!bytes.ok()) return bytes.status();
  std::unique_ptr<LoadedScene> scene;
  std::optional<map::Lanelet2Map> own;
  if (options.scenario_file.empty()) {
    absl::StatusOr<map::Lanelet2Map> loaded = ParseInOwnFrame(options.map_file, *bytes);
    if (!loaded.ok()) return loaded.status();
    own = *std::move(loaded);
  } else {
    SceneSourceOptions source;
    source.scenario_file = options.scenario_file;
    source.map_source = scene::MapSource::kLanelet2;
    source.lanelet2_file = options.map_file;
    source.map_radius_m = options.map_radius_m;
    absl::StatusOr<std::unique_ptr<LoadedScene>> loaded = LoadScene(source);
    if (!loaded.ok()) return loaded.status();
    scene = *std::move(loaded);
  }
  const map::Lanelet2Map& lanelet2 = scene != nullptr ? *scene->lanelet2 : *own;

  WriteSummary summary;
  summary.facts = ReportFacts(lanelet2, scene != nullptr);
  const absl::StatusOr<map::Lanelet2Map> every_lanelet = ParseEveryLanelet(*bytes, lanelet2);
  if (!every_lanelet.ok()) {
    summary.facts.push_back(absl::StrCat("dropped lanelets not drawn: their bounds do not read: ",
                                         every_lanelet.status().message()));
  }
  const std::vector<LaneFeatureRow> features =
      scene != nullptr ? SceneLaneFeatures(scene->encoded) : MapLaneFeatures(lanelet2.lanes.index);
  summary.facts.push_back(
      scene != nullptr
          ? absl::StrFormat("%d lane segments within %g m of the scene's %d nodes", features.size(),
                            options.map_radius_m, scene->encoded.num_nodes)
          : absl::StrFormat("%d lane segments in the map", features.size()));

  if (absl::Status status = MakeOutputDir(out_dir); !status.ok()) return status;
  const std::filesystem::path lanelets_file = out_dir / "lanelets.csv";
  const std::filesystem::path features_file = out_dir / "lane_features.csv";
  const std::filesystem::path svg_file = out_dir / "map.svg";
  if (absl::Status status = WriteTextFile(lanelets_file, LaneletsCsv(lanelet2)); !status.ok()) {
    return status;
  }
  summary.files.push_back(lanelets_file);
  if (absl::Status status = WriteLaneFeaturesCsv(features, features_file); !status.ok()) {
    return status;
  }
  summary.files.push_back(features_file);
  const std::string svg = RenderLanelet2Svg(
      lanelet2, every_lanelet.ok() ? every_lanelet->lanes : lanelet2.lanes, scene.get(), options);
  if (absl::Status status = WriteTextFile(svg_file, svg); !status.ok()) return status;
  summary.files.push_back(svg_file);
  return summary;
}

}  // namespace hivt::inspect
