// Scene preprocessing (docs/spec/preprocessing.md 2-8): a SceneInput plus map lane segments -> the
// HiVT tensors of one scene, with the float64 frame and per-node facts that decoding needs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <ATen/core/Tensor.h>
#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <absl/types/span.h>

#include "map/lane_source.h"
#include "model/hivt_input.h"
#include "scene/scene_input.h"

namespace hivt::scene {

// The served model's preprocessing parameters (docs/spec/preprocessing.md 1). The local radius and
// the class input switch act inside the model only (6.2, 5), so they are model options, not these.
struct PreprocessOptions {
  // Lane segment selection and lane-actor pairs (7.4, 7.5): 100 m default, 125 m recommended for
  // OSM maps; must equal what the model was trained with.
  double map_radius_m = 100.0;
  // Lane segments within map_radius_m that one scene may bring (0: no limit): the lane-actor
  // pairs grow with segments x agents, so a scene over it fails before its pairs are built.
  int max_lane_segments = 0;
  // The field path that errors about the scene's lanes name (e.g. "hd_map.av2_map_json").
  std::string map_field = "map";
  absl::Status Validate() const;
};

// Evaluation and training extras, per agent of SceneInput::agents (same index). Serving passes
// none: every target is then false and agent_category -1.
struct GroundTruth {
  absl::Span<const std::vector<AgentState>> futures;  // kFutureSteps slots each, or empty
  absl::Span<const int> object_categories;            // AV2 object_category, or empty
};

// How a node's city-frame heading was found (docs/spec/preprocessing.md 3.2); the values are the
// fixtures'.
enum class HeadingSource {
  kDisplacement = 1,  // towards p[49] from the latest earlier position that differs from it
  kInputHeading = 2,  // the agent's heading at slot 49
  kDefault = 3,       // 0: no direction known
};

struct SceneNode {
  std::string track_id;
  int input_index = 0;  // into SceneInput::agents
  ObjectType object_type = ObjectType::kUnknown;
  AgentRole role = AgentRole::kOther;
  int num_valid_history = 0;
  bool predict = false;   // predict_mask: IsForecastable (>= 2 valid history slots, class 0-4)
  bool selected = false;  // answered with a forecast: IsSelected under the scene's selection
  HeadingSource heading_source = HeadingSource::kDefault;
  double rotate_angle_rad = 0.0;  // float64 value of rotate_angles[i]
  double heading_city_rad = 0.0;  // wrap(theta + rotate_angle): the node's agent frame (10.1)
  double x_city_m = 0.0;          // input position now (slot 49), city frame
  double y_city_m = 0.0;
};

// Everything decoding needs of one scene, without tensors (batches keep it per scene).
struct SceneMeta {
  std::string scene_id;
  double origin_x_city_m = 0.0;  // scene frame: city = origin + R(theta) scene (3.3)
  double origin_y_city_m = 0.0;
  double theta_rad = 0.0;
  std::vector<SceneNode> nodes;                // node order (3.1)
  std::vector<std::string> dropped_track_ids;  // agents not observed now, input order
  int num_modes = kMaxModes;                   // requested by the scene (10.4)
  int horizon_steps = kFutureSteps;
};

// The tensor set of docs/spec/preprocessing.md 8 for one scene (CPU tensors): the model's inputs
// under their official names, and what the model does not read.
struct EncodedScene {
  SceneMeta meta;
  // x, positions [N, 50, 2]; y [N, 60, 2]; padding_mask [N, 110]; bos_mask [N, 50]; rotate_angles,
  // agent_type [N]; edge_index [2, N(N-1)]; lane_vectors [L, 2]; is_intersections,
  // turn_directions, traffic_controls [L] uint8; lane_actor_index [2, E_AL]; lane_actor_vectors
  // [E_AL, 2]; ptr [0, N]. Float tensors in the scene frame.
  model::HivtInput input;
  at::Tensor predict_mask;    // [N] bool
  at::Tensor agent_category;  // [N] int64, -1 unknown
  at::Tensor lane_positions;  // [L, 2] float32: segment start points (for checks)
  int64_t num_nodes = 0;
  int64_t agent_index = 0;  // the reference node
  int64_t av_index = -1;    // node of the ego vehicle, -1 when absent or not observed now
  // Kept lane segments in tensor order, as the map's LaneSource gave them.
  std::vector<map::LaneSegment> lane_segments;
};

// Builds the scene's tensors. `lanes` holds the map's segments in the city frame (nullptr or empty:
// no map, 7.6). The reference agent is scene::ReferenceAgentIndex's (scene/rules.h, the rule
// validation uses): the focal agent, else the first ego vehicle observed now, else the first agent
// observed now. INVALID_ARGUMENT naming the field (relative to the scene) for input preprocessing
// cannot use: a history scene::CheckHistory refuses (as validation does), no agent observed
// now, a focal agent not observed now, more lane segments than
// options.max_lane_segments (reason invalid_map, naming options.map_field), or ground truth of the
// wrong size.
absl::StatusOr<EncodedScene> PreprocessScene(const SceneInput& scene, const map::LaneSource* lanes,
                                             const PreprocessOptions& options,
                                             const GroundTruth& truth = {});

}  // namespace hivt::scene
