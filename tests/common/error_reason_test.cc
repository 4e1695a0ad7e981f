#include "common/error_reason.h"

#include <gtest/gtest.h>

namespace hivt {
namespace {

TEST(ErrorReasonTest, MakeErrorPrefixesTheMessageAndCarriesTheReason) {
  absl::Status status =
      MakeError(absl::StatusCode::kResourceExhausted, ErrorReason::kQueueFull, "256 queued");
  EXPECT_EQ(status.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(status.message(), "queue_full: 256 queued");
  EXPECT_EQ(ReasonOf(status), ErrorReason::kQueueFull);
}

TEST(ErrorReasonTest, InvalidArgumentNamesTheField) {
  absl::Status status = InvalidArgument(ErrorReason::kInvalidHistory,
                                        "scenes[0].agents[1].states[2].x", "not finite");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(), "invalid_history: scenes[0].agents[1].states[2].x: not finite");
}

TEST(ErrorReasonTest, ForeignStatusesHaveUnknownReason) {
  EXPECT_EQ(ReasonOf(absl::InternalError("x")), ErrorReason::kUnknown);
  EXPECT_EQ(ReasonOf(absl::OkStatus()), ErrorReason::kUnknown);
}

}  // namespace
}  // namespace hivt
