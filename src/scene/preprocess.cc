#include "scene/preprocess.h"

#include <array>
#include <cmath>
#include <optional>
#include <tuple>
#include <utility>
#include <vector>

#include <ATen/ATen.h>
#include <absl/strings/str_cat.h>

#include "common/error_reason.h"
#include "common/status_macros.h"
#include "scene/frame.h"
#include "scene/rules.h"

namespace hivt::scene {
namespace {

constexpr int kH = kHistorySteps;
constexpr int kF = kFutureSteps;
// The lane index measures in the city frame and the spec in the scene frame; the two differ by
// rounding only (~1e-12 m at city coordinates of 1e4 m). Candidates come from a slightly larger
// radius and the spec's test decides in the scene frame.
constexpr double kCandidateMarginM = 1e-6;

struct Slot {
  bool valid = false;
  double x = 0.0;  // city frame
  double y = 0.0;
};

// One agent observed now, in city coordinates, history right-aligned to 50 slots.
struct NodeHistory {
  std::array<Slot, kH> slots;
};

absl::Status CheckTruth(const SceneInput& scene, const GroundTruth& truth) {
  if (!truth.futures.empty() && truth.futures.size() != scene.agents.size()) {
    return InvalidArgument(
        ErrorReason::kInvalidScene, "ground_truth.futures",
        absl::StrCat(truth.futures.size(), " futures for ", scene.agents.size(), " agents"));
  }
  for (size_t a = 0; a < truth.futures.size(); ++a) {
    if (truth.futures[a].size() != static_cast<size_t>(kF)) {
      return InvalidArgument(ErrorReason::kInvalidScene,
                             absl::StrCat("ground_truth.futures[", a, "]"),
                             absl::StrCat(truth.futures[a].size(), " slots; expected ", kF));
    }
    for (size_t k = 0; k < truth.futures[a].size(); ++k) {
      const AgentState& state = truth.futures[a][k];
      if (state.valid && (!std::isfinite(state.x_m) || !std::isfinite(state.y_m))) {
        return InvalidArgument(ErrorReason::kInvalidScene,
                               absl::StrCat("ground_truth.futures[", a, "][", k, "]"),
                               "position not finite");
      }
    }
  }
  if (!truth.object_categories.empty() && truth.object_categories.size() != scene.agents.size()) {
    return InvalidArgument(ErrorReason::kInvalidScene, "ground_truth.object_categories",
                           absl::StrCat(truth.object_categories.size(), " categories for ",
                                        scene.agents.size(), " agents"));
  }
  return absl::OkStatus();
}

// docs/spec/preprocessing.md 2.1 by the rule validation uses (scene/rules.h).
absl::StatusOr<size_t> FindReference(const SceneInput& scene) {
  const int reference = ReferenceAgentIndex(scene);
  if (reference >= 0) return static_cast<size_t>(reference);
  for (size_t a = 0; a < scene.agents.size(); ++a) {
    if (scene.agents[a].role == AgentRole::kFocal) {
      return InvalidArgument(ErrorReason::kInvalidHistory, absl::StrCat("agents[", a, "].states"),
                             "the focal agent, which defines the scene frame, is not observed now");
    }
  }
  return InvalidArgument(ErrorReason::kInvalidScene, "agents", "no agent is observed now");
}

NodeHistory RightAligned(const AgentInput& agent) {
  NodeHistory history;
  const size_t offset = kH - agent.history.size();
  for (size_t t = 0; t < agent.history.size(); ++t) {
    const AgentState& state = agent.history[t];
    history.slots[offset + t] = Slot{state.valid, state.x_m, state.y_m};
  }
  return history;
}

// docs/spec/preprocessing.md 3.2, in float64 city coordinates.
std::pair<double, HeadingSource> CityHeading(const NodeHistory& history, const AgentInput& agent) {
  const Slot& now = history.slots[kNowStep];
  for (int s = kNowStep - 1; s >= 0; --s) {
    const Slot& earlier = history.slots[s];
    if (earlier.valid && (earlier.x != now.x || earlier.y != now.y)) {
      return {std::atan2(now.y - earlier.y, now.x - earlier.x), HeadingSource::kDisplacement};
    }
  }
  if (agent.history.back().heading_rad.has_value()) {
    return {*agent.history.back().heading_rad, HeadingSource::kInputHeading};
  }
  return {0.0, HeadingSource::kDefault};
}

const auto kFloat32 = at::TensorOptions().dtype(at::kFloat);
const auto kInt64 = at::TensorOptions().dtype(at::kLong);
const auto kBool = at::TensorOptions().dtype(at::kBool);
const auto kUint8 = at::TensorOptions().dtype(at::kByte);
const auto kFloat64 = at::TensorOptions().dtype(at::kDouble);

// 3.1 / 3.2: the nodes (the reference first, then every other agent observed now, input order),
// their right-aligned histories and city-frame headings; fills meta.nodes, dropped_track_ids and
// av_index.
void SelectNodes(const SceneInput& scene, size_t reference, EncodedScene& encoded,
                 std::vector<NodeHistory>& histories, std::vector<double>& city_heading) {
  std::vector<size_t> order = {reference};
  for (size_t a = 0; a < scene.agents.size(); ++a) {
    if (a == reference) continue;
    if (IsValidNow(scene.agents[a])) {
      order.push_back(a);
    } else {
      encoded.meta.dropped_track_ids.push_back(scene.agents[a].track_id);
    }
  }
  encoded.num_nodes = static_cast<int64_t>(order.size());
  encoded.agent_index = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    const AgentInput& agent = scene.agents[order[i]];
    histories.push_back(RightAligned(agent));
    SceneNode node;
    node.track_id = agent.track_id;
    node.input_index = static_cast<int>(order[i]);
    node.object_type = agent.object_type;
    node.role = agent.role;
    for (const Slot& slot : histories.back().slots) node.num_valid_history += slot.valid ? 1 : 0;
    node.predict = IsForecastable(agent);
    node.selected = IsSelected(agent, scene.predict);
    double heading_rad = 0.0;
    std::tie(heading_rad, node.heading_source) = CityHeading(histories.back(), agent);
    city_heading.push_back(heading_rad);
    node.x_city_m = histories.back().slots[kNowStep].x;
    node.y_city_m = histories.back().slots[kNowStep].y;
    if (IsEgo(agent) && encoded.av_index < 0) encoded.av_index = static_cast<int64_t>(i);
    encoded.meta.nodes.push_back(std::move(node));
  }
}

// 3.3 / 3.4: the frame of the reference node and every node's rotate angle, in float64.
SceneFrame SetSceneFrame(const std::vector<double>& city_heading, EncodedScene& encoded) {
  SceneMeta& meta = encoded.meta;
  const SceneFrame frame(meta.nodes[0].x_city_m, meta.nodes[0].y_city_m, city_heading[0]);
  meta.origin_x_city_m = frame.origin_x_m();
  meta.origin_y_city_m = frame.origin_y_m();
  meta.theta_rad = frame.theta_rad();
  for (size_t i = 0; i < meta.nodes.size(); ++i) {
    meta.nodes[i].rotate_angle_rad = WrapAngle(city_heading[i] - frame.theta_rad());
    meta.nodes[i].heading_city_rad = WrapAngle(frame.theta_rad() + meta.nodes[i].rotate_angle_rad);
  }
  return frame;
}

// Section 4. Returns each node's scene-frame position now in float64, for the map pairs.
std::vector<Vec2> BuildAgentTensors(const std::vector<NodeHistory>& histories,
                                    const SceneFrame& frame, const GroundTruth& truth,
                                    EncodedScene& encoded) {
  const int64_t n = encoded.num_nodes;
  model::HivtInput& input = encoded.input;
  input.x = at::zeros({n, kH, 2}, kFloat32);
  input.positions = at::zeros({n, kH, 2}, kFloat32);
  input.y = at::zeros({n, kF, 2}, kFloat32);
  input.padding_mask = at::ones({n, kH + kF}, kBool);
  input.bos_mask = at::zeros({n, kH}, kBool);
  input.rotate_angles = at::empty({n}, kFloat32);
  input.agent_type = at::empty({n}, kInt64);
  input.ptr = at::tensor(std::vector<int64_t>{0, n}, kInt64);
  encoded.predict_mask = at::empty({n}, kBool);
  encoded.agent_category = at::empty({n}, kInt64);
  float* x = input.x.data_ptr<float>();
  float* positions = input.positions.data_ptr<float>();
  float* y = input.y.data_ptr<float>();
  bool* padding = input.padding_mask.data_ptr<bool>();
  bool* bos = input.bos_mask.data_ptr<bool>();
  std::vector<Vec2> now_scene(n);
  for (int64_t i = 0; i < n; ++i) {
    const NodeHistory& history = histories[i];
    const SceneNode& node = encoded.meta.nodes[i];
    Vec2 previous{};
    for (int t = 0; t < kH; ++t) {
      const Slot& slot = history.slots[t];
      if (!slot.valid) continue;
      const int64_t step = i * kH + t;
      const Vec2 q = frame.ToScene(slot.x, slot.y);
      positions[2 * step] = static_cast<float>(q.x);
      positions[2 * step + 1] = static_cast<float>(q.y);
      padding[i * (kH + kF) + t] = false;
      const bool previous_valid = t > 0 && history.slots[t - 1].valid;
      bos[step] = !previous_valid;
      if (previous_valid) {
        x[2 * step] = static_cast<float>(q.x - previous.x);
        x[2 * step + 1] = static_cast<float>(q.y - previous.y);
      }
      previous = q;
    }
    now_scene[i] = previous;  // slot kNowStep is valid for every node
    if (node.predict && !truth.futures.empty()) {
      const std::vector<AgentState>& future = truth.futures[node.input_index];
      for (int k = 0; k < kF; ++k) {
        if (!future[k].valid) continue;
        const Vec2 q = frame.ToScene(future[k].x_m, future[k].y_m);
        y[2 * (i * kF + k)] = static_cast<float>(q.x - now_scene[i].x);
        y[2 * (i * kF + k) + 1] = static_cast<float>(q.y - now_scene[i].y);
        padding[i * (kH + kF) + kH + k] = false;
      }
    }
    input.rotate_angles.data_ptr<float>()[i] = static_cast<float>(node.rotate_angle_rad);
    input.agent_type.data_ptr<int64_t>()[i] = static_cast<int64_t>(node.object_type);
    encoded.predict_mask.data_ptr<bool>()[i] = node.predict;
    encoded.agent_category.data_ptr<int64_t>()[i] =
        truth.object_categories.empty() ? -1 : truth.object_categories[node.input_index];
  }
  return now_scene;
}

// 6.1: every ordered pair (j, i), j != i, source-major.
at::Tensor FullEdgeIndex(int64_t n) {
  at::Tensor edge_index = at::empty({2, n * (n - 1)}, kInt64);
  int64_t* sources = edge_index.data_ptr<int64_t>();
  int64_t* targets = sources + n * (n - 1);
  for (int64_t j = 0, e = 0; j < n; ++j) {
    for (int64_t i = 0; i < n; ++i) {
      if (i == j) continue;
      sources[e] = j;
      targets[e] = i;
      ++e;
    }
  }
  return edge_index;
}

// |d| < radius exactly as sqrt(dx^2 + dy^2) < radius decides it, taking the square root only
// within a relative 1e-9 of the boundary, where squaring could round the other way.
bool StrictlyWithin(double dx, double dy, double radius_m) {
  const double squared = dx * dx + dy * dy;
  const double radius_squared = radius_m * radius_m;
  if (squared < radius_squared * (1.0 - 1e-9)) return true;
  if (squared > radius_squared * (1.0 + 1e-9)) return false;
  return std::sqrt(squared) < radius_m;
}

// 7.4 / 7.5: the segments whose start point is strictly within map_radius of a node now, and their
// lane-actor pairs, decided in the scene frame. A first pass marks the pairs of every candidate
// segment so that the tensors are allocated once at their final size; it stops at the first
// segment over options.max_lane_segments, before any tensor of lanes x agents exists.
absl::Status BuildLaneTensors(const map::LaneSource* lanes, const SceneFrame& frame,
                              const std::vector<Vec2>& now_scene, const PreprocessOptions& options,
                              EncodedScene& encoded) {
  const double map_radius_m = options.map_radius_m;
  const int64_t n = encoded.num_nodes;
  const int64_t words = (n + 63) / 64;
  std::vector<map::LaneSegment> candidates;
  if (lanes != nullptr) {
    std::vector<map::Point2> now_city;
    now_city.reserve(n);
    for (const SceneNode& node : encoded.meta.nodes) {
      now_city.push_back({node.x_city_m, node.y_city_m});
    }
    HIVT_ASSIGN_OR_RETURN(candidates,
                          lanes->LaneSegmentsNear(now_city, map_radius_m + kCandidateMarginM));
  }
  std::vector<size_t> kept_candidates;  // positions in `candidates`, in tensor order
  std::vector<Vec2> start(candidates.size());
  std::vector<uint64_t> paired(candidates.size() * words, 0);  // bit i of row c: pair (c, node i)
  int64_t num_pairs = 0;
  for (size_t c = 0; c < candidates.size(); ++c) {
    const map::LaneSegment& segment = candidates[c];
    start[c] = frame.ToScene(segment.start_city_m.x_m, segment.start_city_m.y_m);
    bool kept = false;
    for (int64_t i = 0; i < n; ++i) {
      if (StrictlyWithin(start[c].x - now_scene[i].x, start[c].y - now_scene[i].y, map_radius_m)) {
        paired[c * words + i / 64] |= uint64_t{1} << (i % 64);
        ++num_pairs;
        kept = true;
      }
    }
    if (!kept) continue;
    if (options.max_lane_segments > 0 &&
        encoded.lane_segments.size() >= static_cast<size_t>(options.max_lane_segments)) {
      return InvalidArgument(
          ErrorReason::kInvalidMap, options.map_field,
          absl::StrCat("lane segments within ", map_radius_m, " m of the agents exceed ",
                       "limits.max_lane_segments_per_scene (", options.max_lane_segments,
                       "); the map has ", candidates.size(), " candidates near them"));
    }
    encoded.lane_segments.push_back(segment);
    kept_candidates.push_back(c);
  }

  const int64_t num_lanes = static_cast<int64_t>(encoded.lane_segments.size());
  model::HivtInput& input = encoded.input;
  encoded.lane_positions = at::empty({num_lanes, 2}, kFloat32);
  input.lane_vectors = at::empty({num_lanes, 2}, kFloat32);
  input.is_intersections = at::empty({num_lanes}, kUint8);
  input.turn_directions = at::zeros({num_lanes}, kUint8);   // 7.3: no source has turns
  input.traffic_controls = at::zeros({num_lanes}, kUint8);  // nor traffic controls
  input.lane_actor_index = at::empty({2, num_pairs}, kInt64);
  input.lane_actor_vectors = at::empty({num_pairs, 2}, kFloat32);
  float* positions = encoded.lane_positions.data_ptr<float>();
  float* vectors = input.lane_vectors.data_ptr<float>();
  uint8_t* is_intersections = input.is_intersections.data_ptr<uint8_t>();
  int64_t* pair_lanes = input.lane_actor_index.data_ptr<int64_t>();
  int64_t* pair_nodes = pair_lanes + num_pairs;
  float* pair_vectors = input.lane_actor_vectors.data_ptr<float>();
  int64_t pair = 0;
  for (int64_t lane = 0; lane < num_lanes; ++lane) {
    const size_t c = kept_candidates[lane];
    const map::LaneSegment& segment = candidates[c];
    const Vec2 vector = frame.VectorToScene(segment.end_city_m.x_m - segment.start_city_m.x_m,
                                            segment.end_city_m.y_m - segment.start_city_m.y_m);
    positions[2 * lane] = static_cast<float>(start[c].x);
    positions[2 * lane + 1] = static_cast<float>(start[c].y);
    vectors[2 * lane] = static_cast<float>(vector.x);
    vectors[2 * lane + 1] = static_cast<float>(vector.y);
    is_intersections[lane] = segment.is_intersection;
    for (int64_t i = 0; i < n; ++i) {
      if ((paired[c * words + i / 64] >> (i % 64) & 1) == 0) continue;
      pair_lanes[pair] = lane;
      pair_nodes[pair] = i;
      pair_vectors[2 * pair] = static_cast<float>(start[c].x - now_scene[i].x);
      pair_vectors[2 * pair + 1] = static_cast<float>(start[c].y - now_scene[i].y);
      ++pair;
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status PreprocessOptions::Validate() const {
  if (!(map_radius_m > 0.0) || !std::isfinite(map_radius_m)) {
    return InvalidArgument(ErrorReason::kInvalidScene, "preprocess.map_radius_m",
                           "must be positive and finite");
  }
  if (max_lane_segments < 0) {
    return InvalidArgument(ErrorReason::kInvalidScene, "preprocess.max_lane_segments",
                           "must not be negative (0: no limit)");
  }
  return absl::OkStatus();
}

absl::StatusOr<EncodedScene> PreprocessScene(const SceneInput& scene, const map::LaneSource* lanes,
                                             const PreprocessOptions& options,
                                             const GroundTruth& truth) {
  HIVT_RETURN_IF_ERROR(options.Validate());
  for (size_t a = 0; a < scene.agents.size(); ++a) {
    HIVT_RETURN_IF_ERROR(CheckHistory(scene.agents[a], absl::StrCat("agents[", a, "]")));
  }
  HIVT_RETURN_IF_ERROR(CheckTruth(scene, truth));
  HIVT_ASSIGN_OR_RETURN(const size_t reference, FindReference(scene));

  EncodedScene encoded;
  encoded.meta.scene_id = scene.scene_id;
  encoded.meta.num_modes = scene.num_modes;
  encoded.meta.horizon_steps = scene.horizon_steps;
  std::vector<NodeHistory> histories;
  std::vector<double> city_heading;
  SelectNodes(scene, reference, encoded, histories, city_heading);
  const SceneFrame frame = SetSceneFrame(city_heading, encoded);
  const std::vector<Vec2> now_scene = BuildAgentTensors(histories, frame, truth, encoded);
  encoded.input.edge_index = FullEdgeIndex(encoded.num_nodes);
  HIVT_RETURN_IF_ERROR(BuildLaneTensors(lanes, frame, now_scene, options, encoded));
  return encoded;
}

}  // namespace hivt::scene
