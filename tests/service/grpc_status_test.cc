#include "service/grpc_status.h"

#include <gtest/gtest.h>

#include "common/error_reason.h"

namespace hivt::service {
namespace {

TEST(GrpcStatusTest, KeepsCodeAndMessage) {
  const grpc::Status status = ToGrpcStatus(
      MakeError(absl::StatusCode::kResourceExhausted, ErrorReason::kQueueFull, "full"));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(status.error_message(), "queue_full: full");
  EXPECT_TRUE(ToGrpcStatus(absl::OkStatus()).ok());
  EXPECT_EQ(ToGrpcStatus(absl::DeadlineExceededError("late")).error_code(),
            grpc::StatusCode::DEADLINE_EXCEEDED);
}

// An 8 MB offending token must not become an 8 MB grpc-message: the caller would see
// RESOURCE_EXHAUSTED (metadata too large) instead of the real status.
TEST(GrpcStatusTest, CapsLongMessagesKeepingTheReasonAndFieldPath) {
  const std::string token(8 << 20, '[');
  const grpc::Status status =
      ToGrpcStatus(MakeError(absl::StatusCode::kInvalidArgument, ErrorReason::kInvalidMap,
                             "scenes[0].hd_map.av2_map_json: does not parse at '" + token + "'"));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_LE(status.error_message().size(), kMaxStatusMessageBytes + 3);
  EXPECT_EQ(status.error_message().rfind("invalid_map: scenes[0].hd_map.av2_map_json: ", 0), 0u)
      << status.error_message().substr(0, 80);
  EXPECT_EQ(status.error_message().substr(status.error_message().size() - 3), "\xE2\x80\xA6");
  // A message within the cap is untouched.
  const std::string short_message(kMaxStatusMessageBytes - 20, 'x');
  EXPECT_EQ(ToGrpcStatus(absl::InvalidArgumentError(short_message)).error_message(), short_message);
}

TEST(GrpcStatusTest, NeverSplitsAUtf8Character) {
  // "é" is two bytes; with an odd prefix the cap falls inside one of them.
  std::string message = "x";
  for (int i = 0; i < 400; ++i) message += "\xC3\xA9";
  const std::string capped = CapMessage(message, 10);
  EXPECT_EQ(capped, "x\xC3\xA9\xC3\xA9\xC3\xA9\xC3\xA9\xE2\x80\xA6");
  // Three- and four-byte characters too.
  EXPECT_EQ(CapMessage("\xE2\x82\xAC\xE2\x82\xAC", 4), "\xE2\x82\xAC\xE2\x80\xA6");
  EXPECT_EQ(CapMessage("\xF0\x9F\x98\x80\xF0\x9F\x98\x80", 7), "\xF0\x9F\x98\x80\xE2\x80\xA6");
  EXPECT_EQ(CapMessage("abc", 3), "abc");
}

}  // namespace
}  // namespace hivt::service
