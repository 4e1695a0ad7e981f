#include "service/predict_admission.h"

#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <grpcpp/support/proto_buffer_reader.h>

#include "common/error_reason.h"
#include "service/proto_convert.h"

namespace hivt::service {
namespace {

int64_t VarintBytes(uint64_t value) {
  int64_t bytes = 1;
  while (value >= 0x80) {
    value >>= 7;
    ++bytes;
  }
  return bytes;
}

// A length-delimited field of `payload` bytes; every field of the response messages has a
// number below 16, so a one-byte tag.
int64_t LengthDelimited(int64_t payload) {
  return 1 + VarintBytes(static_cast<uint64_t>(payload)) + payload;
}
// proto3 leaves an empty string out.
int64_t StringField(size_t bytes) {
  return bytes == 0 ? 0 : LengthDelimited(static_cast<int64_t>(bytes));
}

constexpr int64_t kDoubleField = 1 + 8;
constexpr int64_t kSmallVarintField = 1 + 1;  // an enum or bool
// TrajectoryPoint: x, y and the two scales.
constexpr int64_t kPointPayload = 4 * kDoubleField;
// StageTimings: seven doubles.
constexpr int64_t kTimingsPayload = 7 * kDoubleField;
// SceneForecast.map_version: "hd:<log map id>" or "osm:<city>@<version> sha256:<12 hex>".
constexpr int64_t kMapVersionAllowance = 96;
// SceneForecast.map: source, version, region and an HD map's content id ("sha256:<64 hex>", 73
// bytes as a field); its name (a log map id) on top.
constexpr int64_t kMapUsedAllowance = 128;
// SceneForecast.fallback_reason: a sentence naming the missing map (and its id) or the model's
// error.
constexpr int64_t kFallbackReasonAllowance = 256;
// SceneForecast.model: a model's name and version (a card's, or the baseline's).
constexpr int64_t kModelRefAllowance = 160;

int64_t SceneResponseBytes(const scene::SceneInput& scene) {
  const int64_t trajectory =
      LengthDelimited(kDoubleField + int64_t{scene.horizon_steps} * LengthDelimited(kPointPayload));
  std::vector<bool> forecast(scene.agents.size(), false);
  for (int index : scene::SelectedAgents(scene)) forecast[static_cast<size_t>(index)] = true;
  int64_t payload =
      StringField(scene.scene_id.size()) + 2 * kSmallVarintField +
      LengthDelimited(kTimingsPayload) +
      LengthDelimited(kMapVersionAllowance + static_cast<int64_t>(scene.hd_map_id.size())) +
      LengthDelimited(kMapUsedAllowance + static_cast<int64_t>(scene.hd_map_id.size())) +
      LengthDelimited(kFallbackReasonAllowance + static_cast<int64_t>(scene.hd_map_id.size())) +
      LengthDelimited(kModelRefAllowance);
  for (size_t i = 0; i < scene.agents.size(); ++i) {
    const std::string& track_id = scene.agents[i].track_id;
    if (forecast[i]) {
      payload += LengthDelimited(StringField(track_id.size()) + kDoubleField +
                                 int64_t{scene.num_modes} * trajectory);
    } else {
      payload += LengthDelimited(static_cast<int64_t>(track_id.size()));
    }
  }
  return LengthDelimited(payload);
}

}  // namespace

absl::Status ParsePredictRequest(const grpc::ByteBuffer& bytes, v1::PredictRequest* request) {
  grpc::ByteBuffer reading(bytes);  // the reader takes a mutable buffer; this copy shares slices
  grpc::ProtoBufferReader reader(&reading);
  if (!reader.status().ok() || !request->ParseFromZeroCopyStream(&reader)) {
    return InvalidArgument(
        ErrorReason::kInvalidRequest, "request",
        absl::StrCat(bytes.Length(),
                     " bytes that do not decode as a hivt.v1.PredictRequest (truncated or "
                     "malformed, nested too deeply, or a string field that is not UTF-8)"));
  }
  return absl::OkStatus();
}

absl::Status CheckRequestCounts(const v1::PredictRequest& request,
                                const scene::ValidationLimits& limits) {
  if (request.scenes_size() > limits.max_scenes_per_request) {
    return InvalidArgument(
        ErrorReason::kInvalidRequest, "scenes",
        absl::StrCat(request.scenes_size(), " scenes exceed the limit of ",
                     limits.max_scenes_per_request, " (limits.max_scenes_per_request)"));
  }
  for (int i = 0; i < request.scenes_size(); ++i) {
    const v1::Scene& scene = request.scenes(i);
    if (scene.agents_size() > limits.max_agents_per_scene) {
      return InvalidArgument(
          ErrorReason::kInvalidScene, absl::StrCat("scenes[", i, "].agents"),
          absl::StrCat(scene.agents_size(), " agents exceed the limit of ",
                       limits.max_agents_per_scene, " (limits.max_agents_per_scene)"));
    }
    for (int a = 0; a < scene.agents_size(); ++a) {
      const int states = scene.agents(a).states_size();
      if (states > scene::kHistorySteps) {
        return InvalidArgument(
            ErrorReason::kInvalidHistory, absl::StrCat("scenes[", i, "].agents[", a, "].states"),
            absl::StrCat(states, " states, at most ", scene::kHistorySteps, " (5 s at 10 Hz)"));
      }
    }
  }
  return absl::OkStatus();
}

int64_t EstimateResponseBytes(const std::vector<scene::SceneInput>& scenes,
                              const ResponseHeader& header) {
  int64_t bytes = StringField(header.model_name.size()) + StringField(header.model_version.size()) +
                  kSmallVarintField;
  for (const scene::SceneInput& scene : scenes) bytes += SceneResponseBytes(scene);
  return bytes;
}

absl::Status CheckResponseBytes(int64_t answer_bytes, int64_t max_message_bytes, bool about) {
  if (answer_bytes <= max_message_bytes) return absl::OkStatus();
  return InvalidArgument(
      ErrorReason::kInvalidRequest, "scenes",
      absl::StrFormat("the answer would be %s%.1f MB (%d bytes), over server.max_message_bytes "
                      "%d; send fewer scenes or agents",
                      about ? "about " : "", static_cast<double>(answer_bytes) / 1e6, answer_bytes,
                      max_message_bytes));
}

absl::StatusOr<AdmittedRequest> AdmitPredictRequest(const v1::PredictRequest& request,
                                                    const AdmissionLimits& limits,
                                                    map::RegionDirectory* regions) {
  if (absl::Status counts = CheckRequestCounts(request, limits.limits); !counts.ok()) {
    return counts;
  }
  AdmittedRequest admitted;
  absl::StatusOr<std::vector<scene::SceneInput>> scenes =
      FromProto(request, regions, &admitted.frames);
  if (!scenes.ok()) return scenes.status();
  if (absl::Status valid = scene::ValidateScenes(*scenes, limits.limits); !valid.ok()) {
    return valid;
  }
  admitted.estimated_response_bytes = EstimateResponseBytes(*scenes, limits.header);
  if (absl::Status size =
          CheckResponseBytes(admitted.estimated_response_bytes, limits.max_message_bytes, true);
      !size.ok()) {
    return size;
  }
  admitted.scenes = *std::move(scenes);
  return admitted;
}

}  // namespace hivt::service
