#include "inspect/scene_svg.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <set>
#include <utility>
#include <vector>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "common/xml_escape.h"
#include "scene/frame.h"
#include "scene/scene_input.h"

namespace hivt::inspect {
namespace {

constexpr int kH = scene::kHistorySteps;
constexpr int kF = scene::kFutureSteps;

// One colour per AV2 class (class input index 0-9).
constexpr std::array<const char*, scene::kNumObjectTypes> kClassColours = {
    "#1f77b4",  // vehicle
    "#2ca02c",  // pedestrian
    "#9467bd",  // motorcyclist
    "#17becf",  // cyclist
    "#d62728",  // bus
    "#7f7f7f",  // static
    "#bcbd22",  // background
    "#8c564b",  // construction
    "#e377c2",  // riderless_bicycle
    "#aaaaaa",  // unknown
};
constexpr const char* kLaneColour = "#555555";
constexpr const char* kOuterLaneColour = "#cfcfcf";
constexpr const char* kIntersectionColour = "#ff7f0e";
constexpr const char* kFieldColour = "#4a90d9";
constexpr int kLegendPx = 150;

std::vector<double> Doubles(const at::Tensor& tensor) {
  const at::Tensor t = tensor.to(at::kDouble).contiguous();
  return std::vector<double>(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
}

}  // namespace

std::string SvgView::P(double x, double y) const {
  return absl::StrFormat("%.1f,%.1f", X(x), Y(y));
}

void SvgExtent::Add(double x, double y) {
  min_x = std::min(min_x, x);
  max_x = std::max(max_x, x);
  min_y = std::min(min_y, y);
  max_y = std::max(max_y, y);
}

void SvgExtent::Pad(double margin_m) {
  if (min_x > max_x) Add(0.0, 0.0);
  min_x -= margin_m;
  max_x += margin_m;
  min_y -= margin_m;
  max_y += margin_m;
}

SvgView FitView(const SvgExtent& extent, int width_px) {
  return SvgView{extent.min_x, extent.max_y, width_px / (extent.max_x - extent.min_x)};
}

int HeightPx(const SvgExtent& extent, const SvgView& view) {
  return static_cast<int>(std::ceil((extent.max_y - extent.min_y) * view.scale));
}

void AddNodeHistories(const scene::EncodedScene& encoded, SvgExtent* extent) {
  const std::vector<double> positions = Doubles(encoded.input.positions);
  const at::Tensor padding_tensor = encoded.input.padding_mask.contiguous();
  const bool* padded = padding_tensor.data_ptr<bool>();
  for (int64_t i = 0; i < encoded.num_nodes; ++i) {
    for (int t = 0; t < kH; ++t) {
      if (!padded[i * (kH + kF) + t]) {
        extent->Add(positions[(i * kH + t) * 2], positions[(i * kH + t) * 2 + 1]);
      }
    }
  }
}

std::string OpenSvg(int width_px, int height_px, int legend_px) {
  std::string svg = absl::StrFormat(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\" "
      "font-family=\"sans-serif\" font-size=\"13\">\n",
      width_px + legend_px, height_px, width_px + legend_px, height_px);
  absl::StrAppendFormat(&svg, "<rect width=\"%d\" height=\"%d\" fill=\"#ffffff\"/>\n",
                        width_px + legend_px, height_px);
  // Everything drawn in metres stays inside the drawing, left of the legend.
  absl::StrAppendFormat(&svg,
                        "<clipPath id=\"map\"><rect width=\"%d\" height=\"%d\"/></clipPath>\n"
                        "<g clip-path=\"url(#map)\">\n",
                        width_px, height_px);
  return svg;
}

void CloseSvgDrawing(std::string* svg) { absl::StrAppend(svg, "</g>\n"); }

void AppendScaleBar(const SvgView& view, int height_px, std::string* svg) {
  const double bar_m = 50.0;
  absl::StrAppendFormat(svg,
                        "<line x1=\"20\" y1=\"%d\" x2=\"%.1f\" y2=\"%d\" stroke=\"#000\" "
                        "stroke-width=\"3\"/><text x=\"20\" y=\"%d\">%g m</text>\n",
                        height_px - 20, 20 + bar_m * view.scale, height_px - 20, height_px - 28,
                        bar_m);
}

std::set<int> AppendSceneNodes(const scene::EncodedScene& encoded, const SvgView& view,
                               bool show_future, std::string* svg) {
  const scene::SceneMeta& meta = encoded.meta;
  const std::vector<double> positions = Doubles(encoded.input.positions);
  const std::vector<double> y = Doubles(encoded.input.y);
  const at::Tensor padding_tensor = encoded.input.padding_mask.contiguous();
  const bool* padded = padding_tensor.data_ptr<bool>();
  const double px_per_m = view.scale;
  std::set<int> classes_present;
  for (int64_t i = encoded.num_nodes - 1; i >= 0; --i) {  // node 0 (reference) on top
    const scene::SceneNode& node = meta.nodes[i];
    const int type = static_cast<int>(node.object_type);
    classes_present.insert(type);
    const char* colour = kClassColours[type];
    std::string path;
    bool open = false;
    for (int t = 0; t < kH; ++t) {
      if (padded[i * (kH + kF) + t]) {
        open = false;
        continue;
      }
      absl::StrAppend(&path, open ? " L" : " M",
                      view.P(positions[(i * kH + t) * 2], positions[(i * kH + t) * 2 + 1]));
      open = true;
    }
    absl::StrAppendFormat(svg,
                          "<path d=\"%s\" fill=\"none\" stroke=\"%s\" stroke-width=\"1.6\" "
                          "stroke-opacity=\"0.8\"/>\n",
                          path, colour);
    const double cx = positions[(i * kH + scene::kNowStep) * 2],
                 cy = positions[(i * kH + scene::kNowStep) * 2 + 1];
    if (show_future && node.predict) {
      std::string future = absl::StrCat("M", view.P(cx, cy));
      for (int k = 0; k < kF; ++k) {
        if (padded[i * (kH + kF) + kH + k]) continue;
        absl::StrAppend(&future, " L",
                        view.P(cx + y[(i * kF + k) * 2], cy + y[(i * kF + k) * 2 + 1]));
      }
      absl::StrAppendFormat(svg,
                            "<path d=\"%s\" fill=\"none\" stroke=\"%s\" stroke-width=\"1.2\" "
                            "stroke-dasharray=\"4 3\"/>\n",
                            future, colour);
    }
    const double r_px = std::max(3.0, 1.2 * px_per_m) * (i == 0 ? 1.6 : 1.0);
    const double heading = node.rotate_angle_rad;  // in the scene frame
    const double tip = r_px + std::max(5.0, 2.5 * px_per_m);
    absl::StrAppendFormat(svg,
                          "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"%s\" "
                          "stroke-width=\"1.6\"/>\n",
                          view.X(cx), view.Y(cy), view.X(cx) + tip * std::cos(heading),
                          view.Y(cy) - tip * std::sin(heading), colour);
    absl::StrAppendFormat(svg,
                          "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\" fill=\"%s\" stroke=\"%s\" "
                          "stroke-width=\"%s\"><title>node %d, track %s, %s%s</title></circle>\n",
                          view.X(cx), view.Y(cy), r_px, node.predict ? colour : "#ffffff",
                          i == 0 ? "#000000" : colour, i == 0 ? "2.2" : "1.4", i,
                          XmlEscape(node.track_id),
                          std::string(scene::ObjectTypeName(node.object_type)),
                          node.predict ? ", predicted" : ", context only");
    if (i == 0 || i == encoded.av_index) {
      absl::StrAppendFormat(svg, "<text x=\"%.1f\" y=\"%.1f\" font-weight=\"bold\">%s</text>\n",
                            view.X(cx) + r_px + 3, view.Y(cy) - r_px - 3,
                            i == 0 ? "reference" : "AV");
    }
  }
  return classes_present;
}

void AppendNodeLegend(const std::set<int>& classes, int x, int* y, std::string* svg) {
  for (int type : classes) {
    absl::StrAppendFormat(svg,
                          "<circle cx=\"%d\" cy=\"%d\" r=\"5\" fill=\"%s\"/><text x=\"%d\" "
                          "y=\"%d\">%s</text>\n",
                          x + 11, *y, kClassColours[type], x + 28, *y + 4,
                          std::string(scene::ObjectTypeName(static_cast<scene::ObjectType>(type))));
    *y += 20;
  }
  absl::StrAppendFormat(svg,
                        "<circle cx=\"%d\" cy=\"%d\" r=\"5\" fill=\"#fff\" stroke=\"#333\"/>"
                        "<text x=\"%d\" y=\"%d\">context only</text>\n",
                        x + 11, *y, x + 28, *y + 4);
  *y += 20;
}

void AppendLineLegend(const char* colour, double stroke, const std::string& label, int x, int* y,
                      std::string* svg, const char* dash) {
  const std::string dash_attribute =
      *dash == '\0' ? "" : absl::StrFormat(" stroke-dasharray=\"%s\"", dash);
  absl::StrAppendFormat(svg,
                        "<line x1=\"%d\" y1=\"%d\" x2=\"%d\" y2=\"%d\" stroke=\"%s\" "
                        "stroke-width=\"%g\"%s/><text x=\"%d\" y=\"%d\">%s</text>\n",
                        x, *y, x + 22, *y, colour, stroke, dash_attribute, x + 28, *y + 4,
                        XmlEscape(label));
  *y += 20;
}

std::string RenderSceneSvg(const LoadedScene& loaded, const SvgOptions& options) {
  const scene::EncodedScene& encoded = loaded.encoded;
  const scene::SceneMeta& meta = encoded.meta;
  const int64_t n = encoded.num_nodes;
  const double radius = loaded.options.map_radius_m;
  const std::vector<double> positions = Doubles(encoded.input.positions);
  const std::vector<double> lane_positions = Doubles(encoded.lane_positions);
  const std::vector<double> lane_vectors = Doubles(encoded.input.lane_vectors);
  const at::Tensor intersections_tensor = encoded.input.is_intersections.contiguous();
  const uint8_t* is_intersection = intersections_tensor.data_ptr<uint8_t>();
  const int64_t num_lanes = encoded.lane_positions.size(0);

  // Extent: what the model reads (nodes now and their histories, kept lane segments); the
  // receptive field around it is clipped by the picture.
  SvgExtent extent;
  AddNodeHistories(encoded, &extent);
  for (int64_t l = 0; l < num_lanes; ++l) {
    extent.Add(lane_positions[2 * l], lane_positions[2 * l + 1]);
    extent.Add(lane_positions[2 * l] + lane_vectors[2 * l],
               lane_positions[2 * l + 1] + lane_vectors[2 * l + 1]);
  }
  extent.Pad(options.margin_m);
  const SvgView view = FitView(extent, options.width_px);
  const int width = options.width_px;
  const int height = HeightPx(extent, view);
  const double px_per_m = view.scale;

  std::string svg = OpenSvg(width, height, kLegendPx);
  // Receptive field: the union of the map_radius discs, outlined (one translucent group, so
  // overlaps do not darken).
  absl::StrAppend(&svg, "<g opacity=\"0.35\">\n");
  for (int64_t i = 0; i < n; ++i) {
    absl::StrAppendFormat(&svg,
                          "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\" fill=\"none\" "
                          "stroke=\"%s\" stroke-width=\"3\"/>\n",
                          view.X(positions[(i * kH + scene::kNowStep) * 2]),
                          view.Y(positions[(i * kH + scene::kNowStep) * 2 + 1]), radius * px_per_m,
                          kFieldColour);
  }
  for (int64_t i = 0; i < n; ++i) {
    absl::StrAppendFormat(&svg, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"%.1f\" fill=\"#cfe0f5\"/>\n",
                          view.X(positions[(i * kH + scene::kNowStep) * 2]),
                          view.Y(positions[(i * kH + scene::kNowStep) * 2 + 1]), radius * px_per_m);
  }
  absl::StrAppend(&svg, "</g>\n");

  // The map's other segments, converted with the scene frame, faint.
  if (loaded.lanes != nullptr) {
    const scene::SceneFrame frame(meta.origin_x_city_m, meta.origin_y_city_m, meta.theta_rad);
    std::set<std::pair<int64_t, int>> kept;
    for (const map::LaneSegment& segment : encoded.lane_segments) {
      kept.emplace(segment.polyline_id, segment.segment_index);
    }
    absl::StrAppendFormat(&svg, "<g stroke=\"%s\" stroke-width=\"1\">\n", kOuterLaneColour);
    for (const map::LaneSegment& segment : loaded.lanes->AllSegments()) {
      if (kept.count({segment.polyline_id, segment.segment_index}) > 0) continue;
      const scene::Vec2 a = frame.ToScene(segment.start_city_m.x_m, segment.start_city_m.y_m);
      const scene::Vec2 b = frame.ToScene(segment.end_city_m.x_m, segment.end_city_m.y_m);
      if (std::max(a.x, b.x) < extent.min_x || std::min(a.x, b.x) > extent.max_x ||
          std::max(a.y, b.y) < extent.min_y || std::min(a.y, b.y) > extent.max_y) {
        continue;
      }
      absl::StrAppendFormat(&svg, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\"/>\n",
                            view.X(a.x), view.Y(a.y), view.X(b.x), view.Y(b.y));
    }
    absl::StrAppend(&svg, "</g>\n");
  }
  // The kept segments, as the model receives them (lane_positions, lane_vectors).
  for (int pass = 0; pass < 2; ++pass) {
    absl::StrAppendFormat(&svg, "<g stroke=\"%s\" stroke-width=\"%s\">\n",
                          pass == 0 ? kLaneColour : kIntersectionColour, pass == 0 ? "1.4" : "2.4");
    for (int64_t l = 0; l < num_lanes; ++l) {
      if ((is_intersection[l] != 0) != (pass == 1)) continue;
      const double ax = lane_positions[2 * l], ay = lane_positions[2 * l + 1];
      absl::StrAppendFormat(&svg, "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\"/>\n",
                            view.X(ax), view.Y(ay), view.X(ax + lane_vectors[2 * l]),
                            view.Y(ay + lane_vectors[2 * l + 1]));
    }
    absl::StrAppend(&svg, "</g>\n");
  }

  const std::set<int> classes_present = AppendSceneNodes(encoded, view, options.show_future, &svg);
  CloseSvgDrawing(&svg);

  AppendScaleBar(view, height, &svg);
  absl::StrAppendFormat(
      &svg,
      "<text x=\"10\" y=\"20\" font-size=\"15\" font-weight=\"bold\">%s</text>\n"
      "<text x=\"10\" y=\"38\">%s map, %d nodes, %d lane segments within %g m, %d lane-actor "
      "pairs; scene frame (reference heading to the right)</text>\n",
      XmlEscape(meta.scene_id), std::string(scene::MapSourceName(loaded.options.map_source)), n,
      num_lanes, radius, encoded.input.lane_actor_index.size(1));

  // Legend.
  int ly = 60;
  const int lx = width + 10;
  AppendLineLegend(kLaneColour, 1.4, "lane segment", lx, &ly, &svg);
  AppendLineLegend(kIntersectionColour, 2.4, "intersection", lx, &ly, &svg);
  AppendLineLegend(kOuterLaneColour, 1, "outside field", lx, &ly, &svg);
  absl::StrAppendFormat(&svg,
                        "<rect x=\"%d\" y=\"%d\" width=\"22\" height=\"12\" fill=\"#cfe0f5\" "
                        "stroke=\"%s\"/><text x=\"%d\" y=\"%d\">receptive field</text>\n",
                        lx, ly - 6, kFieldColour, lx + 28, ly + 4);
  ly += 28;
  AppendNodeLegend(classes_present, lx, &ly, &svg);
  absl::StrAppend(&svg, "</svg>\n");
  return svg;
}

}  // namespace hivt::inspect
