// RenderSceneSvg: one scene as the model sees it, in the scene frame (reference agent at the
// origin, heading along +x, drawn pointing right): the map's lane segments (those inside the
// receptive field bold, intersection segments highlighted), every node coloured by class with its
// 50-step history and heading, the reference agent, and the receptive field (map_radius around
// each node now). Its pieces (view, extent, nodes, legend) also draw the Lanelet2 map of
// lanelet2_inspect.h.
#pragma once

#include <limits>
#include <set>
#include <string>

#include "inspect/scene_source.h"
#include "scene/preprocess.h"

namespace hivt::inspect {

struct SvgOptions {
  int width_px = 1100;       // image width; the height follows the scene's aspect ratio
  double margin_m = 15.0;    // around the drawn content
  bool show_future = false;  // the ground-truth future of predicted nodes, dashed
};

std::string RenderSceneSvg(const LoadedScene& scene, const SvgOptions& options = {});

// Metres (scene or city frame) -> pixels (y up in metres, down in SVG).
struct SvgView {
  double min_x = 0.0;
  double max_y = 0.0;
  double scale = 1.0;  // pixels per metre
  double X(double x) const { return (x - min_x) * scale; }
  double Y(double y) const { return (max_y - y) * scale; }
  std::string P(double x, double y) const;  // "x,y" in pixels
};

// The box around what a drawing shows, in metres.
struct SvgExtent {
  double min_x = std::numeric_limits<double>::infinity();
  double max_x = -std::numeric_limits<double>::infinity();
  double min_y = std::numeric_limits<double>::infinity();
  double max_y = -std::numeric_limits<double>::infinity();
  void Add(double x, double y);
  // Grows the box by `margin_m` on every side (around the origin when nothing was added).
  void Pad(double margin_m);
};

// The view that draws `extent` `width_px` wide, and the height that takes.
SvgView FitView(const SvgExtent& extent, int width_px);
int HeightPx(const SvgExtent& extent, const SvgView& view);

// Adds the valid history positions of every node (scene frame).
void AddNodeHistories(const scene::EncodedScene& encoded, SvgExtent* extent);

// The opening of an SVG with a drawing `width_px` x `height_px` and a legend column `legend_px`
// wide on its right: the white background and the clip group of the drawing, which
// CloseSvgDrawing ends.
std::string OpenSvg(int width_px, int height_px, int legend_px);
void CloseSvgDrawing(std::string* svg);
// A 50 m bar in the bottom left corner of a drawing `height_px` high.
void AppendScaleBar(const SvgView& view, int height_px, std::string* svg);

// Every node of `encoded` in the scene frame: its history (split at gaps), its ground-truth future
// when `show_future` and it is predicted, its position now and heading, the reference agent and
// the AV labelled. Returns the classes drawn (object type indices), for AppendNodeLegend.
std::set<int> AppendSceneNodes(const scene::EncodedScene& encoded, const SvgView& view,
                               bool show_future, std::string* svg);
// Legend rows for `classes` and the context-only marker, from (x, *y) down; moves *y on.
void AppendNodeLegend(const std::set<int>& classes, int x, int* y, std::string* svg);
// A legend row for a line of `colour` and `stroke` pixels (dashed when `dash` is not empty).
void AppendLineLegend(const char* colour, double stroke, const std::string& label, int x, int* y,
                      std::string* svg, const char* dash = "");

}  // namespace hivt::inspect
