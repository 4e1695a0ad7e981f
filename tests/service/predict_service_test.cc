// PredictionServiceImpl in-process behind a real gRPC server on 127.0.0.1:0: how calls that
// never reach the model are answered and counted.
#include <chrono>
#include <map>
#include <memory>
#include <string>

#include <absl/synchronization/notification.h>
#include <absl/time/clock.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <prometheus/registry.h>

#include "common/clock.h"
#include "common/mutex.h"
#include "service/request_builders.h"
#include "service/services.h"
#include "serving/dynamic_batcher.h"
#include "serving/metrics.h"
#include "serving/scheduler.h"
#include "support/recording_predictor.h"

namespace hivt::service {
namespace {

constexpr char kPredictMethod[] = "/hivt.v1.PredictionService/Predict";
const absl::Duration kSafetyNet = absl::Seconds(60);

class PredictServiceTest : public ::testing::Test {
 protected:
  void Start(int64_t max_message_bytes = 16 << 20) {
    serving::BatcherOptions options;
    batcher_ = std::make_unique<serving::DynamicBatcher>(predictor_, options, cpu_, device_, clock_,
                                                         metrics_.ForBatcher("fake", "cpu"));
    service_ = std::make_unique<PredictionServiceImpl>(
        *batcher_, predictor_.Info(), scene::ValidationLimits(), metrics_, max_message_bytes);
    grpc::ServerBuilder builder;
    int port = 0;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    ASSERT_NE(server_, nullptr);
    ASSERT_NE(port, 0);
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(port),
                                   grpc::InsecureChannelCredentials());
  }

  void TearDown() override {
    gate_.Notify();
    if (server_ != nullptr) server_->Shutdown(std::chrono::system_clock::now());
    if (batcher_ != nullptr) batcher_->Drain(absl::Now());
    device_.Stop();
    cpu_.Stop();
  }

  // Sends `bytes` as the Predict request, as a client written from the proto alone could.
  grpc::Status CallWithBytes(const std::string& bytes) {
    grpc::GenericStub stub(channel_);
    grpc::Slice slice(bytes);
    grpc::ByteBuffer request(&slice, 1);
    grpc::ByteBuffer response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    absl::Notification done;
    grpc::Status status;
    stub.UnaryCall(&context, kPredictMethod, grpc::StubOptions(), &request, &response,
                   [&](grpc::Status got) {
                     status = std::move(got);
                     done.Notify();
                   });
    EXPECT_TRUE(done.WaitForNotificationWithTimeout(kSafetyNet));
    return status;
  }

  double Counter(const std::string& name, const std::map<std::string, std::string>& labels) {
    for (const prometheus::MetricFamily& family : registry_.Collect()) {
      if (family.name != name) continue;
      for (const prometheus::ClientMetric& metric : family.metric) {
        std::map<std::string, std::string> have;
        for (const auto& label : metric.label) have[label.name] = label.value;
        if (have == labels) return metric.counter.value;
      }
    }
    return -1;
  }
  double Requests(const std::string& code) {
    return Counter("hivt_requests_total", {{"method", "Predict"}, {"code", code}});
  }
  double Failures(const std::string& reason) {
    return Counter("hivt_request_failures_total", {{"reason", reason}});
  }
  // A call is counted when it is done, which may be just after its client has the status.
  void WaitForRequests(const std::string& code, double value) {
    const absl::Time give_up = absl::Now() + kSafetyNet;
    while (Requests(code) < value && absl::Now() < give_up) std::this_thread::yield();
  }

  prometheus::Registry registry_;
  serving::Metrics metrics_{registry_};
  hivt::Notification gate_;
  testing::RecordingPredictor predictor_;
  RealClock clock_;
  serving::ThreadPoolScheduler cpu_{"prepare", 1};
  serving::ThreadPoolScheduler device_{"batch", 1};
  std::unique_ptr<serving::DynamicBatcher> batcher_;
  std::unique_ptr<PredictionServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  std::shared_ptr<grpc::Channel> channel_;
};

TEST_F(PredictServiceTest, UndecodableBytesAreInvalidArgumentWithAReasonAndCounted) {
  Start();
  const std::string valid = OneAgentRequest().SerializeAsString();
  const std::string nested_groups(10000, '\x0b');  // start group, field 1, ten thousand deep
  const std::vector<std::string> undecodable = {
      std::string("\xff\xff\xff\xff\xff\xff", 6),  // random bytes: a varint that never ends
      valid.substr(0, valid.size() / 2),           // truncated
      std::string("\x00\x01", 2),                  // tag 0
      nested_groups,
      std::string("\x0a\x04\x0a\x02\xff\xfe", 6),  // scenes[0].scene_id not UTF-8
  };
  for (const std::string& bytes : undecodable) {
    const grpc::Status status = CallWithBytes(bytes);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_EQ(status.error_message().rfind("invalid_request: request: ", 0), 0u)
        << status.error_message();
  }
  WaitForRequests("INVALID_ARGUMENT", undecodable.size());
  EXPECT_EQ(Requests("INVALID_ARGUMENT"), static_cast<double>(undecodable.size()));
  EXPECT_EQ(Failures("invalid_request"), static_cast<double>(undecodable.size()));
  EXPECT_EQ(Requests("UNIMPLEMENTED"), 0.0);
  // The same path answers a valid request.
  EXPECT_TRUE(CallWithBytes(valid).ok());
  WaitForRequests("OK", 1);
  EXPECT_EQ(Requests("OK"), 1.0);
  EXPECT_EQ(predictor_.Batches().size(), 1u);
}

TEST_F(PredictServiceTest, AnAnswerOverTheMessageLimitIsRefusedBeforeAnyWorkAndCounted) {
  // One scene, every agent forecast: about 14 kB per agent; 100 agents are over 1 MB.
  Start(/*max_message_bytes=*/1 << 20);
  v1::PredictRequest request = OneAgentRequest();
  v1::Agent agent = request.scenes(0).agents(0);
  agent.set_role(v1::AGENT_ROLE_OTHER);
  for (int i = 0; i < 100; ++i) {
    agent.set_track_id("other-" + std::to_string(i));
    *request.mutable_scenes(0)->add_agents() = agent;
  }
  const grpc::Status status = CallWithBytes(request.SerializeAsString());
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
  EXPECT_NE(status.error_message().find("scenes: the answer would be about 1."), std::string::npos)
      << status.error_message();
  EXPECT_NE(status.error_message().find("over server.max_message_bytes 1048576"), std::string::npos)
      << status.error_message();
  WaitForRequests("INVALID_ARGUMENT", 1);
  EXPECT_EQ(Requests("INVALID_ARGUMENT"), 1.0);
  EXPECT_EQ(Requests("OK"), 0.0);
  EXPECT_TRUE(predictor_.Batches().empty()) << "the model ran for an answer that cannot be sent";
}

TEST_F(PredictServiceTest, AnExpiredDeadlineIsCountedAsDeadlineExceeded) {
  predictor_.SetGate(&gate_);  // the batch runs until the test ends
  Start();
  auto stub = v1::PredictionService::NewStub(channel_);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(300));
  v1::PredictResponse response;
  const grpc::Status status = stub->Predict(&context, OneAgentRequest(), &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  WaitForRequests("DEADLINE_EXCEEDED", 1);
  EXPECT_EQ(Requests("DEADLINE_EXCEEDED"), 1.0);
  EXPECT_EQ(Requests("CANCELLED"), 0.0);
  EXPECT_EQ(Failures("deadline_exceeded"), 1.0);
  EXPECT_EQ(Failures("unknown"), 0.0);
}

TEST_F(PredictServiceTest, AClientCancelIsCountedAsCancelled) {
  predictor_.SetGate(&gate_);
  Start();
  auto stub = v1::PredictionService::NewStub(channel_);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  v1::PredictResponse response;
  const v1::PredictRequest request = OneAgentRequest();
  absl::Notification done;
  grpc::Status status;
  stub->async()->Predict(&context, &request, &response, [&](grpc::Status got) {
    status = std::move(got);
    done.Notify();
  });
  // Once the batch holds the scene, the client gives up.
  const absl::Time give_up = absl::Now() + kSafetyNet;
  while (predictor_.Batches().empty() && batcher_->OutstandingRequests() == 0 &&
         absl::Now() < give_up) {
    std::this_thread::yield();
  }
  context.TryCancel();
  ASSERT_TRUE(done.WaitForNotificationWithTimeout(kSafetyNet));
  EXPECT_EQ(status.error_code(), grpc::StatusCode::CANCELLED);
  WaitForRequests("CANCELLED", 1);
  EXPECT_EQ(Requests("CANCELLED"), 1.0);
  EXPECT_EQ(Requests("DEADLINE_EXCEEDED"), 0.0);
}

}  // namespace
}  // namespace hivt::service
