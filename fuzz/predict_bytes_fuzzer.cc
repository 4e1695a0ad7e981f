// Arbitrary bytes through what the Predict handler does with a call's request before the
// batcher: decoding the gRPC byte buffer (protobuf's parse onto an arena, as the handler does),
// the count limits on the message, FromProto, validation against the default limits and the
// bound on the answer's size. Every input ends in an answer: OK or a status with a reason.
#include <cstdlib>
#include <string>

#include <google/protobuf/arena.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/slice.h>

#include "common/error_reason.h"
#include "fuzz_target.h"
#include "service/grpc_status.h"
#include "service/predict_admission.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // Split across slices as a transport delivers a message: the reader walks slice by slice.
  const size_t half = size / 2;
  grpc::Slice slices[2] = {grpc::Slice(data, half), grpc::Slice(data + half, size - half)};
  const grpc::ByteBuffer bytes(slices, 2);
  google::protobuf::Arena arena;
  auto* request = google::protobuf::Arena::CreateMessage<hivt::v1::PredictRequest>(&arena);
  absl::Status status = hivt::service::ParsePredictRequest(bytes, request);
  if (status.ok()) {
    hivt::service::AdmissionLimits limits;
    limits.header = {"hivt-64-av2-small", "1"};
    absl::StatusOr<hivt::service::AdmittedRequest> admitted =
        hivt::service::AdmitPredictRequest(*request, limits, nullptr);
    status = admitted.status();
    if (admitted.ok() && admitted->estimated_response_bytes > limits.max_message_bytes) abort();
  }
  if (!status.ok()) {
    // A refusal always says why, within the size a status may carry.
    if (hivt::ReasonOf(status) == hivt::ErrorReason::kUnknown) abort();
    const grpc::Status sent = hivt::service::ToGrpcStatus(status);
    if (sent.error_message().size() > hivt::service::kMaxStatusMessageBytes + 3) abort();
  }
  return 0;
}
