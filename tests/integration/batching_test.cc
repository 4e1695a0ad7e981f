// Dynamic batching through the real hivt-server: concurrent calls share forwards, a full queue
// answers RESOURCE_EXHAUSTED with a retry hint, a cancelled call leaves the queue, and SIGTERM
// sends queued work before exiting.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <thread>

#include <absl/synchronization/notification.h>
#include <absl/time/clock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>

#include "bundled_scenes.h"
#include "common/paths.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
#include "support/server_process.h"

namespace hivt {
namespace {

using testing::ServerProcess;

v1::Scene RealScene() { return BundledSceneWithoutMap("0a1e6f0a-1817-4a98-b02e-db8c9327d151"); }

v1::PredictRequest RequestOf(int scenes) {
  v1::PredictRequest request;
  const v1::Scene scene = RealScene();
  for (int i = 0; i < scenes; ++i) *request.add_scenes() = scene;
  return request;
}

class BatchingTest : public ::testing::Test {
 protected:
  // Starts the constant-velocity server with config `yaml` (its batching: section).
  void StartWith(const std::string& yaml) {
    const std::string path = ::testing::TempDir() + "/batching_" +
                             ::testing::UnitTest::GetInstance()->current_test_info()->name() +
                             ".yaml";
    std::ofstream(path) << yaml;
    absl::StatusOr<std::unique_ptr<ServerProcess>> server =
        ServerProcess::Start({"--config", path, "--predictor", "constant_velocity"});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(64 << 20);
    channel_ = grpc::CreateCustomChannel(server_->grpc_address(),
                                         grpc::InsecureChannelCredentials(), args);
    stub_ = v1::PredictionService::NewStub(channel_);
  }
  std::string Metrics() { return testing::ScrapeMetrics(*server_); }
  void WaitForMetric(const std::string& series, double value) {
    testing::WaitForMetric(*server_, series, [value](double read) { return read == value; });
  }
  static void SetDeadline(grpc::ClientContext* context, std::chrono::milliseconds in) {
    context->set_deadline(std::chrono::system_clock::now() + in);
  }

  // One asynchronous Predict; `done` is notified with its status.
  struct Call {
    grpc::ClientContext context;
    v1::PredictResponse response;
    grpc::Status status;
    absl::Notification done;
  };
  void StartCall(const v1::PredictRequest& request, Call* call) {
    SetDeadline(&call->context, std::chrono::seconds(30));
    stub_->async()->Predict(&call->context, &request, &call->response, [call](grpc::Status status) {
      call->status = std::move(status);
      call->done.Notify();
    });
  }

  std::unique_ptr<ServerProcess> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::PredictionService::Stub> stub_;
};

const absl::Duration kSafetyNet = absl::Seconds(60);

TEST_F(BatchingTest, ConcurrentCallsShareForwardPasses) {
  // A long batch delay and a batch of exactly the calls in flight: one forward serves all.
  StartWith("batching:\n  max_batch_scenes: 6\n  max_batch_delay_ms: 5000\n");
  const v1::PredictRequest request = RequestOf(1);
  std::vector<std::unique_ptr<Call>> calls;
  for (int i = 0; i < 6; ++i) {
    calls.push_back(std::make_unique<Call>());
    StartCall(request, calls.back().get());
  }
  for (auto& call : calls) {
    ASSERT_TRUE(call->done.WaitForNotificationWithTimeout(kSafetyNet));
    ASSERT_TRUE(call->status.ok()) << call->status.error_message();
    EXPECT_EQ(call->response.scenes_size(), 1);
  }
  // A call is counted once it is done, which may be a moment after its client has the status.
  WaitForMetric(R"(hivt_predict_duration_seconds_count{map_source="none"})", 6.0);
  const std::string metrics = Metrics();
  EXPECT_EQ(testing::MetricValue(
                metrics, R"(hivt_batch_scenes_count{device="cpu",model="constant-velocity"})"),
            1.0)
      << metrics;
  EXPECT_EQ(testing::MetricValue(
                metrics, R"(hivt_batch_scenes_sum{device="cpu",model="constant-velocity"})"),
            6.0);
  EXPECT_EQ(
      testing::MetricValue(metrics, R"(hivt_predict_duration_seconds_count{map_source="none"})"),
      6.0);
}

TEST_F(BatchingTest, MaxConcurrentStreamsLetsOneConnectionHaveOneCallInFlight) {
  // Calls that reach the server together would share a forward (the test above); with one stream
  // per connection the second waits in the client until the first is answered, so each forms a
  // batch of its own after the batch delay.
  StartWith(
      "server:\n  max_concurrent_streams: 1\n"
      "batching:\n  max_batch_scenes: 3\n  max_batch_delay_ms: 300\n");
  const v1::PredictRequest request = RequestOf(1);
  {
    Call settle;  // the connection's settings, limit included, are known after one call
    StartCall(request, &settle);
    ASSERT_TRUE(settle.done.WaitForNotificationWithTimeout(kSafetyNet));
    ASSERT_TRUE(settle.status.ok()) << settle.status.error_message();
  }
  std::vector<std::unique_ptr<Call>> calls;
  for (int i = 0; i < 3; ++i) {
    calls.push_back(std::make_unique<Call>());
    StartCall(request, calls.back().get());
  }
  for (auto& call : calls) {
    ASSERT_TRUE(call->done.WaitForNotificationWithTimeout(kSafetyNet));
    ASSERT_TRUE(call->status.ok()) << call->status.error_message();
  }
  const std::string metrics = Metrics();
  EXPECT_EQ(testing::MetricValue(
                metrics, R"(hivt_batch_scenes_count{device="cpu",model="constant-velocity"})"),
            4.0)
      << metrics;
  EXPECT_EQ(testing::MetricValue(
                metrics, R"(hivt_batch_scenes_sum{device="cpu",model="constant-velocity"})"),
            4.0);
}

TEST_F(BatchingTest, ARequestOverMaxMessageBytesIsRefusedWithItsSize) {
  StartWith("server:\n  max_message_bytes: 1048576\n");
  const size_t scene_bytes = RequestOf(1).ByteSizeLong();
  const v1::PredictRequest request =
      RequestOf(static_cast<int>(std::min<size_t>(64, (1 << 20) / scene_bytes + 1)));
  ASSERT_GT(request.ByteSizeLong(), 1048576u);
  grpc::ClientContext context;
  SetDeadline(&context, std::chrono::seconds(30));
  v1::PredictResponse response;
  const grpc::Status status = stub_->Predict(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  EXPECT_NE(status.error_message().find("1048576"), std::string::npos) << status.error_message();
  // A request within the limit is still answered.
  grpc::ClientContext small_context;
  SetDeadline(&small_context, std::chrono::seconds(30));
  const v1::PredictRequest small = RequestOf(1);
  ASSERT_LT(small.ByteSizeLong(), 1048576u);
  EXPECT_TRUE(stub_->Predict(&small_context, small, &response).ok());
}

// An answer larger than max_message_bytes is refused before any work, with its size, and
// counted as refused: gRPC would fail the send after the whole forward, and the call used to be
// counted OK.
TEST_F(BatchingTest, AnAnswerOverMaxMessageBytesIsRefusedUpFrontAndCountedAsRefused) {
  StartWith("server:\n  max_message_bytes: 1048576\n");
  // The bundled scene answers about 0.3 MB with every agent forecast: four are over 1 MiB.
  v1::PredictRequest request = RequestOf(4);
  ASSERT_LT(request.ByteSizeLong(), 1048576u);
  grpc::ClientContext context;
  SetDeadline(&context, std::chrono::seconds(30));
  v1::PredictResponse response;
  const grpc::Status status = stub_->Predict(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_NE(status.error_message().find("the answer would be about 1."), std::string::npos)
      << status.error_message();
  EXPECT_NE(status.error_message().find("over server.max_message_bytes 1048576"), std::string::npos)
      << status.error_message();
  // Three fit and are answered.
  grpc::ClientContext fits_context;
  SetDeadline(&fits_context, std::chrono::seconds(30));
  const grpc::Status fits = stub_->Predict(&fits_context, RequestOf(3), &response);
  EXPECT_TRUE(fits.ok()) << fits.error_message();
  WaitForMetric(R"(hivt_request_duration_seconds_count{method="Predict"})", 2.0);
  const std::string metrics = Metrics();
  EXPECT_EQ(testing::MetricValue(
                metrics, R"(hivt_requests_total{code="INVALID_ARGUMENT",method="Predict"})"),
            1.0)
      << metrics;
  EXPECT_EQ(testing::MetricValue(metrics, R"(hivt_requests_total{code="OK",method="Predict"})"),
            1.0);
  EXPECT_EQ(testing::MetricValue(
                metrics, R"(hivt_batch_scenes_sum{device="cpu",model="constant-velocity"})"),
            3.0)
      << "the refused request reached the model";
}

TEST_F(BatchingTest, AFullQueueAnswersResourceExhaustedWithARetryHint) {
  StartWith(
      "limits:\n  max_scenes_per_request: 4\n"
      "batching:\n  max_batch_scenes: 64\n  max_batch_delay_ms: 5000\n  max_queued_scenes: 4\n");
  Call filling;
  const v1::PredictRequest four = RequestOf(4);
  StartCall(four, &filling);
  // Wait until the first call's four scenes fill the queue (it holds them for up to 5 s), so
  // the next call cannot be queued ahead of it.
  const std::string queued = R"(hivt_queued_scenes{device="cpu",model="constant-velocity"})";
  WaitForMetric(queued, 4.0);
  ASSERT_EQ(testing::MetricValue(Metrics(), queued), 4.0);
  grpc::ClientContext context;
  SetDeadline(&context, std::chrono::seconds(30));
  v1::PredictResponse response;
  const grpc::Status refused = stub_->Predict(&context, RequestOf(1), &response);
  std::string retry_after;
  const auto& trailers = context.GetServerTrailingMetadata();
  auto found = trailers.find("retry-after-ms");
  if (found != trailers.end()) retry_after.assign(found->second.data(), found->second.size());
  ASSERT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("queue_full"), std::string::npos);
  ASSERT_FALSE(retry_after.empty()) << "no retry-after-ms trailer";
  EXPECT_GE(std::stoi(retry_after), 1);
  ASSERT_TRUE(filling.done.WaitForNotificationWithTimeout(kSafetyNet));
  EXPECT_TRUE(filling.status.ok()) << filling.status.error_message();
  EXPECT_GE(
      testing::MetricValue(
          Metrics(), R"(hivt_batcher_rejections_total{device="cpu",model="constant-velocity",)"
                     R"(reason="queue_full"})"),
      1.0);
}

TEST_F(BatchingTest, ACancelledCallLeavesTheQueue) {
  StartWith("batching:\n  max_batch_scenes: 64\n  max_batch_delay_ms: 20000\n");
  Call call;
  const v1::PredictRequest request = RequestOf(1);
  StartCall(request, &call);
  // Wait until the scene is queued, then cancel; the batch delay is far longer than the test.
  const std::string queued = R"(hivt_queued_scenes{device="cpu",model="constant-velocity"})";
  WaitForMetric(queued, 1.0);
  ASSERT_EQ(testing::MetricValue(Metrics(), queued), 1.0);
  call.context.TryCancel();
  ASSERT_TRUE(call.done.WaitForNotificationWithTimeout(kSafetyNet));
  EXPECT_EQ(call.status.error_code(), grpc::StatusCode::CANCELLED);
  const std::string cancelled =
      R"(hivt_batcher_rejections_total{device="cpu",model="constant-velocity",reason="cancelled"})";
  WaitForMetric(cancelled, 1.0);
  EXPECT_EQ(testing::MetricValue(Metrics(), cancelled), 1.0);
  EXPECT_EQ(testing::MetricValue(Metrics(), queued), 0.0);
}

TEST_F(BatchingTest, SigtermSendsQueuedWorkAndExitsZero) {
  StartWith("batching:\n  max_batch_scenes: 64\n  max_batch_delay_ms: 20000\n");
  Call call;
  const v1::PredictRequest request = RequestOf(2);
  StartCall(request, &call);
  const std::string queued = R"(hivt_queued_scenes{device="cpu",model="constant-velocity"})";
  WaitForMetric(queued, 2.0);
  ASSERT_EQ(testing::MetricValue(Metrics(), queued), 2.0);
  EXPECT_EQ(server_->SignalAndWait(SIGTERM), 0);
  ASSERT_TRUE(call.done.WaitForNotificationWithTimeout(kSafetyNet));
  EXPECT_TRUE(call.status.ok()) << "queued work is sent at once on drain: "
                                << call.status.error_message();
  EXPECT_EQ(call.response.scenes_size(), 2);
}

}  // namespace
}  // namespace hivt
