// RenderSceneSvg: one scene as the model sees it, in the scene frame (reference agent at the
// origin, heading along +x, drawn pointing right): the map's lane segments (those inside the
// receptive field bold, intersection segments highlighted), every node coloured by class with its
// 50-step history and heading, the reference agent, and the receptive field (map_radius around
// each node now).
#pragma once

#include <string>

#include "inspect/scene_source.h"

namespace hivt::inspect {

struct SvgOptions {
  int width_px = 1100;       // image width; the height follows the scene's aspect ratio
  double margin_m = 15.0;    // around the drawn content
  bool show_future = false;  // the ground-truth future of predicted nodes, dashed
};

std::string RenderSceneSvg(const LoadedScene& scene, const SvgOptions& options = {});

}  // namespace hivt::inspect
