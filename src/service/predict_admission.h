// The Predict handler's work before the batcher, as plain functions: decoding the request
// bytes, the cheap count limits on the message, conversion and validation, and the bound on the
// answer's size. The service calls them in that order; fuzz/predict_bytes_fuzzer.cc drives them
// with arbitrary bytes.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <absl/status/status.h>
#include <absl/status/statusor.h>
#include <grpcpp/support/byte_buffer.h>

#include "hivt/v1/prediction_service.pb.h"
#include "scene/scene_input.h"
#include "scene/validation.h"
#include "service/frames.h"

namespace hivt::service {

// Parses `bytes` into `request` (which may live on an arena). Bytes that do not decode as a
// hivt.v1.PredictRequest (truncated, a bad tag or wire type, groups nested past protobuf's
// recursion limit, a string field that is not UTF-8) are INVALID_ARGUMENT, reason
// invalid_request, naming the size.
absl::Status ParsePredictRequest(const grpc::ByteBuffer& bytes, v1::PredictRequest* request);

// The count limits, checked on the message before any conversion: the number of scenes
// (limits.max_scenes_per_request), agents per scene (limits.max_agents_per_scene) and states
// per agent (scene::kHistorySteps). Messages as scene::ValidateScenes words them.
absl::Status CheckRequestCounts(const v1::PredictRequest& request,
                                const scene::ValidationLimits& limits);

// What the answer will carry besides the forecasts (PredictResponse's model fields).
struct ResponseHeader {
  std::string model_name;
  std::string model_version;
};

// An upper bound of the serialized PredictResponse for `scenes` (validated): every forecast
// agent (scene::SelectedAgents) with num_modes trajectories of horizon_steps points, every
// other agent's track id, and per scene its id, timings and an allowance for the map version
// and fallback reason. Exact but for those allowances and for fields that serialize smaller
// when zero; tests/service/predict_admission_test.cc checks it against real answers.
int64_t EstimateResponseBytes(const std::vector<scene::SceneInput>& scenes,
                              const ResponseHeader& header);

// INVALID_ARGUMENT, reason invalid_request, when `answer_bytes` exceed `max_message_bytes`
// (server.max_message_bytes): "scenes: the answer would be about N MB (B bytes), over
// server.max_message_bytes M; send fewer scenes or agents". `about` is false for an exact size.
absl::Status CheckResponseBytes(int64_t answer_bytes, int64_t max_message_bytes, bool about);

struct AdmissionLimits {
  scene::ValidationLimits limits;
  int64_t max_message_bytes = 16 << 20;
  ResponseHeader header;
};

struct AdmittedRequest {
  std::vector<scene::SceneInput> scenes;
  std::vector<ResponseFrame> frames;  // each scene's frame, for its answer
  int64_t estimated_response_bytes = 0;
};

// A decoded request through the count limits, FromProto, scene::ValidateScenes and the answer
// size bound, in that order; the first failure is returned.
absl::StatusOr<AdmittedRequest> AdmitPredictRequest(const v1::PredictRequest& request,
                                                    const AdmissionLimits& limits,
                                                    map::RegionDirectory* regions);

}  // namespace hivt::service
