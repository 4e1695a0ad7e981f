#include "service/predict_admission.h"

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <absl/strings/str_cat.h>
#include <grpcpp/support/byte_buffer.h>
#include <grpcpp/support/slice.h>
#include <gtest/gtest.h>

#include "common/config_reader.h"
#include "common/error_reason.h"
#include "common/paths.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
#include "service/proto_convert.h"
#include "serving/constant_velocity_predictor.h"

namespace hivt::service {
namespace {

grpc::ByteBuffer BufferOf(const std::string& bytes) {
  grpc::Slice slice(bytes);
  return grpc::ByteBuffer(&slice, 1);
}

// Every bundled scene (data/scenes), all agents to forecast.
std::vector<v1::Scene> BundledScenes() {
  std::vector<v1::Scene> scenes;
  for (const auto& entry : std::filesystem::directory_iterator(SourceDir() / "data/scenes")) {
    absl::StatusOr<scene::ScenarioFile> scenario =
        scene::ReadScenarioCsv(entry.path() / "scenario.csv");
    EXPECT_TRUE(scenario.ok()) << scenario.status();
    if (!scenario.ok()) continue;
    client::SceneRequestOptions options;
    options.map_source = v1::MAP_SOURCE_NONE;
    absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
    EXPECT_TRUE(scene.ok()) << scene.status();
    if (!scene.ok()) continue;
    scene->set_predict_agents(v1::AGENT_SELECTION_ALL);
    scenes.push_back(*std::move(scene));
  }
  EXPECT_GE(scenes.size(), 4u);
  return scenes;
}

// The answer of the constant-velocity predictor to `request`, as the service serializes it.
int64_t RealAnswerBytes(const v1::PredictRequest& request, const ResponseHeader& header) {
  std::vector<ResponseFrame> frames;
  absl::StatusOr<std::vector<scene::SceneInput>> scenes = FromProto(request, nullptr, &frames);
  EXPECT_TRUE(scenes.ok()) << scenes.status();
  serving::ConstantVelocityPredictor predictor;
  absl::StatusOr<std::vector<scene::SceneForecast>> forecasts = predictor.Predict(*scenes);
  EXPECT_TRUE(forecasts.ok()) << forecasts.status();
  v1::PredictResponse response;
  response.set_model_name(header.model_name);
  response.set_model_version(header.model_version);
  response.set_model_trained(true);
  for (size_t i = 0; i < forecasts->size(); ++i) {
    scene::SceneForecast& forecast = (*forecasts)[i];
    // Real timings are all non-zero.
    forecast.timings = {1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3};
    EXPECT_TRUE(ToProto(forecast, frames[i], response.add_scenes()).ok());
  }
  return static_cast<int64_t>(response.ByteSizeLong());
}

const ResponseHeader kHeader{"hivt-64-av2-small", "1"};

TEST(PredictAdmissionTest, TheAnswerEstimateIsAnUpperBoundWithinTwentyPercentOnRealScenes) {
  for (const v1::Scene& scene : BundledScenes()) {
    for (int modes : {6, 1}) {
      for (int horizon : {60, 30}) {
        v1::PredictRequest request;
        *request.add_scenes() = scene;
        request.mutable_scenes(0)->set_num_modes(modes);
        request.mutable_scenes(0)->set_horizon_steps(horizon);
        absl::StatusOr<std::vector<scene::SceneInput>> inputs = FromProto(request, nullptr);
        ASSERT_TRUE(inputs.ok()) << inputs.status();
        const int64_t estimate = EstimateResponseBytes(*inputs, kHeader);
        const int64_t actual = RealAnswerBytes(request, kHeader);
        EXPECT_GE(estimate, actual) << scene.scene_id() << " modes " << modes;
        EXPECT_LE(estimate, actual * 12 / 10) << scene.scene_id() << " modes " << modes;
      }
    }
    // Fewer agents selected, a smaller estimate: the focal agent alone.
    v1::PredictRequest request;
    *request.add_scenes() = scene;
    absl::StatusOr<std::vector<scene::SceneInput>> all = FromProto(request, nullptr);
    request.mutable_scenes(0)->set_predict_agents(v1::AGENT_SELECTION_FOCAL);
    absl::StatusOr<std::vector<scene::SceneInput>> focal = FromProto(request, nullptr);
    ASSERT_TRUE(all.ok() && focal.ok());
    EXPECT_LT(EstimateResponseBytes(*focal, kHeader) * 10, EstimateResponseBytes(*all, kHeader));
    EXPECT_GE(EstimateResponseBytes(*focal, kHeader), RealAnswerBytes(request, kHeader));
  }
}

TEST(PredictAdmissionTest, ARequestWhoseAnswerWouldExceedTheMessageLimitIsRefusedWithTheNumbers) {
  const v1::Scene scene = BundledScenes().front();
  AdmissionLimits limits;
  limits.header = kHeader;
  limits.max_message_bytes = 4 << 20;  // a few bundled scenes
  v1::PredictRequest request;
  while (request.scenes_size() < 64) {
    *request.add_scenes() = scene;
    request.mutable_scenes()->rbegin()->set_scene_id(std::to_string(request.scenes_size()));
    absl::StatusOr<std::vector<scene::SceneInput>> inputs = FromProto(request, nullptr);
    ASSERT_TRUE(inputs.ok());
    if (EstimateResponseBytes(*inputs, kHeader) > limits.max_message_bytes) break;
  }
  absl::StatusOr<AdmittedRequest> admitted = AdmitPredictRequest(request, limits, nullptr);
  ASSERT_FALSE(admitted.ok());
  EXPECT_EQ(admitted.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReasonOf(admitted.status()), ErrorReason::kInvalidRequest);
  const std::string message(admitted.status().message());
  EXPECT_NE(message.find("invalid_request: scenes: the answer would be about "), std::string::npos)
      << message;
  EXPECT_NE(message.find("over server.max_message_bytes 4194304; send fewer scenes or agents"),
            std::string::npos)
      << message;
  // One scene fewer fits and is admitted, with its estimate.
  request.mutable_scenes()->RemoveLast();
  ASSERT_GE(request.scenes_size(), 1);
  admitted = AdmitPredictRequest(request, limits, nullptr);
  ASSERT_TRUE(admitted.ok()) << admitted.status();
  EXPECT_LE(admitted->estimated_response_bytes, limits.max_message_bytes);
  EXPECT_EQ(admitted->scenes.size(), static_cast<size_t>(request.scenes_size()));
  EXPECT_EQ(admitted->frames.size(), admitted->scenes.size());
}

// limits.max_scenes_per_request as deployed: that many of the largest bundled scene, every agent
// forecast, answer within server.max_message_bytes.
TEST(PredictAdmissionTest, TheDeployedSceneLimitFitsTheMessageLimitWithRealScenes) {
  // deploy/server.yaml states every key (tests/server/server_config_test.cc).
  absl::StatusOr<ConfigNode> deployed = ConfigNode::ParseFile(SourceDir() / "deploy/server.yaml");
  ASSERT_TRUE(deployed.ok()) << deployed.status();
  absl::StatusOr<std::optional<ConfigNode>> server = deployed->Child("server");
  absl::StatusOr<std::optional<ConfigNode>> deployed_limits = deployed->Child("limits");
  ASSERT_TRUE(server.ok() && *server && deployed_limits.ok() && *deployed_limits);
  scene::ValidationLimits validation;
  int max_message_bytes = 0;
  ASSERT_TRUE(
      (*deployed_limits)->Read("max_scenes_per_request", &validation.max_scenes_per_request).ok());
  ASSERT_TRUE(
      (*deployed_limits)->Read("max_agents_per_scene", &validation.max_agents_per_scene).ok());
  ASSERT_TRUE((*server)->Read("max_message_bytes", &max_message_bytes).ok());
  ASSERT_GT(max_message_bytes, 0);
  int64_t largest = 0;
  v1::Scene largest_scene;
  for (const v1::Scene& scene : BundledScenes()) {
    v1::PredictRequest one;
    *one.add_scenes() = scene;
    const int64_t bytes = RealAnswerBytes(one, kHeader);
    if (bytes > largest) {
      largest = bytes;
      largest_scene = scene;
    }
  }
  v1::PredictRequest request;
  for (int i = 0; i < validation.max_scenes_per_request; ++i) {
    *request.add_scenes() = largest_scene;
  }
  AdmissionLimits limits{validation, max_message_bytes, kHeader};
  absl::StatusOr<AdmittedRequest> admitted = AdmitPredictRequest(request, limits, nullptr);
  ASSERT_TRUE(admitted.ok()) << admitted.status();
  EXPECT_LE(RealAnswerBytes(request, kHeader), max_message_bytes);
}

TEST(PredictAdmissionTest, BytesThatDoNotDecodeAreInvalidArgumentNamingTheirSize) {
  v1::PredictRequest valid;
  valid.add_scenes()->set_scene_id("s");
  const std::string serialized = valid.SerializeAsString();
  // Field 1 (scenes) holding field 1 (scene_id) with bytes that are not UTF-8.
  const std::string bad_utf8 = std::string("\x0a\x04\x0a\x02\xff\xfe", 6);
  const std::string nested_groups = [] {
    std::string groups;
    for (int i = 0; i < 10000; ++i) groups += '\x0b';  // start group, field 1
    return groups;
  }();
  for (const std::string& bytes :
       {std::string("\xff\xff\xff\xff\xff", 5), serialized.substr(0, serialized.size() - 1),
        std::string("\x00\x01", 2), bad_utf8, nested_groups}) {
    google::protobuf::Arena arena;
    auto* request = google::protobuf::Arena::CreateMessage<v1::PredictRequest>(&arena);
    const absl::Status status = ParsePredictRequest(BufferOf(bytes), request);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
    EXPECT_EQ(ReasonOf(status), ErrorReason::kInvalidRequest);
    EXPECT_NE(status.message().find(absl::StrCat("request: ", bytes.size(),
                                                 " bytes that do not "
                                                 "decode as a hivt.v1.PredictRequest")),
              std::string::npos)
        << status;
  }
  google::protobuf::Arena arena;
  auto* request = google::protobuf::Arena::CreateMessage<v1::PredictRequest>(&arena);
  ASSERT_TRUE(ParsePredictRequest(BufferOf(serialized), request).ok());
  EXPECT_EQ(request->scenes(0).scene_id(), "s");
}

// A WGS84 scene whose conversion would fail (latitude 91) but that breaks a count limit first:
// the limit answers, so nothing was converted.
v1::PredictRequest Wgs84RequestWithABadLatitude(int agents, int states) {
  v1::PredictRequest request;
  v1::Scene* scene = request.add_scenes();
  scene->set_scene_id("s");
  scene->set_city(v1::CITY_PITTSBURGH);
  scene->set_frame(v1::COORDINATE_FRAME_WGS84);
  for (int a = 0; a < agents; ++a) {
    v1::Agent* agent = scene->add_agents();
    agent->set_track_id(std::to_string(a));
    agent->set_object_type(v1::OBJECT_TYPE_VEHICLE);
    for (int t = 0; t < states; ++t) {
      v1::AgentState* state = agent->add_states();
      state->set_valid(true);
      state->set_x(-79.95);
      state->set_y(91.0);
    }
  }
  return request;
}

TEST(PredictAdmissionTest, CountLimitsAreCheckedBeforeConversion) {
  AdmissionLimits limits;
  limits.limits.max_agents_per_scene = 4;
  limits.limits.max_scenes_per_request = 2;
  // Within every limit, the latitude is what fails: conversion ran.
  absl::Status status =
      AdmitPredictRequest(Wgs84RequestWithABadLatitude(4, 50), limits, nullptr).status();
  EXPECT_NE(status.message().find("latitude 91"), std::string::npos) << status;

  status = AdmitPredictRequest(Wgs84RequestWithABadLatitude(5, 50), limits, nullptr).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find(
                "scenes[0].agents: 5 agents exceed the limit of 4 (limits.max_agents_per_scene)"),
            std::string::npos)
      << status;

  status = AdmitPredictRequest(Wgs84RequestWithABadLatitude(4, 51), limits, nullptr).status();
  EXPECT_EQ(ReasonOf(status), ErrorReason::kInvalidHistory);
  EXPECT_NE(status.message().find("scenes[0].agents[0].states: 51 states, at most 50"),
            std::string::npos)
      << status;

  v1::PredictRequest three = Wgs84RequestWithABadLatitude(1, 50);
  *three.add_scenes() = three.scenes(0);
  *three.add_scenes() = three.scenes(0);
  status = AdmitPredictRequest(three, limits, nullptr).status();
  EXPECT_NE(status.message().find("scenes: 3 scenes exceed the limit of 2 "
                                  "(limits.max_scenes_per_request)"),
            std::string::npos)
      << status;
}

}  // namespace
}  // namespace hivt::service
