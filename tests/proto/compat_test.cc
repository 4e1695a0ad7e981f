// Wire compatibility of hivt.v1 (docs/api.md: "v1 only grows", §9): the current protos against
// baseline_v1/, a frozen copy of the contract as first released, each loaded from the descriptor
// set that protoc wrote at build time.
#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/unknown_field_set.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "hivt/v1/prediction_service.pb.h"

namespace hivt {
namespace {

namespace pb = google::protobuf;

using ::testing::ElementsAre;
using ::testing::IsEmpty;
using ::testing::UnorderedElementsAre;

// A descriptor set and the pool built from it.
struct ProtoSet {
  pb::FileDescriptorSet files;
  std::unique_ptr<pb::DescriptorPool> pool;
};

// A pool of `files`, which are in dependency order as protoc writes them; a file that does not
// build is missing from the pool and fails the test.
std::unique_ptr<pb::DescriptorPool> BuildPool(const pb::FileDescriptorSet& files) {
  auto pool = std::make_unique<pb::DescriptorPool>();
  for (const pb::FileDescriptorProto& file : files.file()) {
    EXPECT_NE(pool->BuildFile(file), nullptr) << file.name() << " does not build";
  }
  return pool;
}

ProtoSet LoadProtoSet(const std::string& path) {
  ProtoSet set;
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in && set.files.ParseFromIstream(&in)) << "cannot read descriptor set " << path;
  set.pool = BuildPool(set.files);
  return set;
}

const ProtoSet& Baseline() {
  static const ProtoSet* const baseline = new ProtoSet(LoadProtoSet(HIVT_BASELINE_DESCRIPTOR_SET));
  return *baseline;
}

const ProtoSet& Current() {
  static const ProtoSet* const current = new ProtoSet(LoadProtoSet(HIVT_CURRENT_DESCRIPTOR_SET));
  return *current;
}

// The current set with one of its files replaced by `file`.
std::unique_ptr<pb::DescriptorPool> CurrentWith(const pb::FileDescriptorProto& file) {
  pb::FileDescriptorSet files = Current().files;
  for (pb::FileDescriptorProto& each : *files.mutable_file()) {
    if (each.name() == file.name()) each = file;
  }
  return BuildPool(files);
}

std::string TypeName(const pb::FieldDescriptor& field) {
  if (field.message_type() != nullptr) return field.message_type()->full_name();
  if (field.enum_type() != nullptr) return field.enum_type()->full_name();
  return field.type_name();
}

// Repeated, proto3 `optional` (explicit presence) or a plain singular field.
std::string Label(const pb::FieldDescriptor& field) {
  if (field.is_repeated()) return "repeated";
  if (field.is_required()) return "required";
  return field.has_optional_keyword() ? "optional" : "singular";
}

// The real oneof of a field; a proto3 `optional` field's synthetic oneof is its label.
std::string OneofName(const pb::FieldDescriptor& field) {
  const pb::OneofDescriptor* oneof = field.real_containing_oneof();
  return oneof == nullptr ? "none" : oneof->name();
}

// Walks every file of a baseline set and finds its elements in the current pool: types by full
// name, fields and enum values by number, methods by name.
class BreakingChangeFinder {
 public:
  explicit BreakingChangeFinder(const pb::DescriptorPool& current) : current_(current) {}

  std::vector<std::string> Find(const ProtoSet& baseline) {
    for (const pb::FileDescriptorProto& proto : baseline.files.file()) {
      const pb::FileDescriptor* file = baseline.pool->FindFileByName(proto.name());
      if (file == nullptr) continue;  // BuildPool has failed the test
      if (current_.FindFileByName(file->name()) == nullptr) Report(file->name(), "gone");
      for (int i = 0; i < file->message_type_count(); ++i) CheckMessage(*file->message_type(i));
      for (int i = 0; i < file->enum_type_count(); ++i) CheckEnum(*file->enum_type(i));
      for (int i = 0; i < file->service_count(); ++i) CheckService(*file->service(i));
    }
    return found_;
  }

 private:
  void CheckMessage(const pb::Descriptor& baseline) {
    const pb::Descriptor* current = current_.FindMessageTypeByName(baseline.full_name());
    if (current == nullptr) {
      Report(baseline.full_name(), "gone");
      return;
    }
    for (int i = 0; i < baseline.field_count(); ++i) CheckField(*baseline.field(i), *current);
    for (int i = 0; i < baseline.nested_type_count(); ++i) CheckMessage(*baseline.nested_type(i));
    for (int i = 0; i < baseline.enum_type_count(); ++i) CheckEnum(*baseline.enum_type(i));
  }

  void CheckField(const pb::FieldDescriptor& baseline, const pb::Descriptor& message) {
    const std::string element = absl::StrCat(baseline.full_name(), " (", baseline.number(), ")");
    const pb::FieldDescriptor* current = message.FindFieldByNumber(baseline.number());
    if (current == nullptr) {
      const pb::FieldDescriptor* renumbered = message.FindFieldByName(baseline.name());
      Report(element,
             renumbered == nullptr ? "gone" : absl::StrCat("renumbered to ", renumbered->number()));
      return;
    }
    ReportChange(element, "name", baseline.name(), current->name());
    ReportChange(element, "type", TypeName(baseline), TypeName(*current));
    ReportChange(element, "label", Label(baseline), Label(*current));
    ReportChange(element, "oneof", OneofName(baseline), OneofName(*current));
  }

  void CheckEnum(const pb::EnumDescriptor& baseline) {
    const pb::EnumDescriptor* current = current_.FindEnumTypeByName(baseline.full_name());
    if (current == nullptr) {
      Report(baseline.full_name(), "gone");
      return;
    }
    for (int i = 0; i < baseline.value_count(); ++i) {
      const pb::EnumValueDescriptor& value = *baseline.value(i);
      const std::string element = absl::StrCat(baseline.full_name(), " value ", value.number());
      const pb::EnumValueDescriptor* now = current->FindValueByNumber(value.number());
      if (now == nullptr) {
        Report(element, absl::StrCat(value.name(), " gone"));
      } else {
        ReportChange(element, "name", value.name(), now->name());
      }
    }
  }

  void CheckService(const pb::ServiceDescriptor& baseline) {
    const pb::ServiceDescriptor* current = current_.FindServiceByName(baseline.full_name());
    if (current == nullptr) {
      Report(baseline.full_name(), "gone");
      return;
    }
    for (int i = 0; i < baseline.method_count(); ++i) {
      const pb::MethodDescriptor& method = *baseline.method(i);
      const pb::MethodDescriptor* now = current->FindMethodByName(method.name());
      if (now == nullptr) {
        Report(method.full_name(), "gone");
        continue;
      }
      ReportChange(method.full_name(), "request",
                   Signature(method.input_type()->full_name(), method.client_streaming()),
                   Signature(now->input_type()->full_name(), now->client_streaming()));
      ReportChange(method.full_name(), "response",
                   Signature(method.output_type()->full_name(), method.server_streaming()),
                   Signature(now->output_type()->full_name(), now->server_streaming()));
    }
  }

  static std::string Signature(const std::string& type, bool streaming) {
    return streaming ? absl::StrCat("stream ", type) : type;
  }

  void ReportChange(const std::string& element, const std::string& aspect,
                    const std::string& baseline, const std::string& current) {
    if (baseline != current) Report(element, absl::StrCat(aspect, " ", baseline, " now ", current));
  }

  void Report(const std::string& element, const std::string& what) {
    found_.push_back(absl::StrCat(element, ": ", what));
  }

  const pb::DescriptorPool& current_;
  std::vector<std::string> found_;
};

// Every way in which `current` lacks or misreads what a program built on `baseline` sends or
// expects, one line each ("hivt.v1.Scene.city (2): renumbered to 12"); empty when `current` only
// adds to the baseline.
std::vector<std::string> BreakingChanges(const ProtoSet& baseline,
                                         const pb::DescriptorPool& current) {
  return BreakingChangeFinder(current).Find(baseline);
}

TEST(WireCompatibilityTest, CurrentProtosKeepEveryBaselineFieldEnumValueAndMethod) {
  ASSERT_EQ(Baseline().files.file_size(), 3) << "scene, forecast and prediction_service";
  EXPECT_THAT(BreakingChanges(Baseline(), *Current().pool), IsEmpty());
}

// The checker's own tests: each breaks a copy of the current protos in one way, which the checker
// must report as exactly that one line. They edit a field of a top-level message.
pb::FileDescriptorProto FileOf(const pb::FileDescriptor& file) {
  pb::FileDescriptorProto proto;
  file.CopyTo(&proto);
  return proto;
}

pb::FieldDescriptorProto& MutableField(pb::FileDescriptorProto& file,
                                       const pb::FieldDescriptor& field) {
  return *file.mutable_message_type(field.containing_type()->index())->mutable_field(field.index());
}

TEST(BreakingChangesTest, ReportsARenumberedField) {
  const pb::FieldDescriptor* probability =
      Current().pool->FindFieldByName("hivt.v1.Trajectory.probability");
  ASSERT_NE(probability, nullptr);
  pb::FileDescriptorProto file = FileOf(*probability->file());
  MutableField(file, *probability).set_number(9);
  EXPECT_THAT(BreakingChanges(Baseline(), *CurrentWith(file)),
              ElementsAre("hivt.v1.Trajectory.probability (1): renumbered to 9"));
}

TEST(BreakingChangesTest, ReportsARetypedField) {
  const pb::FieldDescriptor* horizon =
      Current().pool->FindFieldByName("hivt.v1.Scene.horizon_steps");
  ASSERT_NE(horizon, nullptr);
  pb::FileDescriptorProto file = FileOf(*horizon->file());
  MutableField(file, *horizon).set_type(pb::FieldDescriptorProto::TYPE_INT64);
  EXPECT_THAT(BreakingChanges(Baseline(), *CurrentWith(file)),
              ElementsAre("hivt.v1.Scene.horizon_steps (7): type int32 now int64"));
}

TEST(BreakingChangesTest, ReportsARepeatedFieldMadeSingular) {
  const pb::FieldDescriptor* agents = Current().pool->FindFieldByName("hivt.v1.Scene.agents");
  ASSERT_NE(agents, nullptr);
  pb::FileDescriptorProto file = FileOf(*agents->file());
  MutableField(file, *agents).set_label(pb::FieldDescriptorProto::LABEL_OPTIONAL);
  EXPECT_THAT(BreakingChanges(Baseline(), *CurrentWith(file)),
              ElementsAre("hivt.v1.Scene.agents (5): label repeated now singular"));
}

TEST(BreakingChangesTest, ReportsAFieldMovedOutOfItsOneof) {
  const pb::FieldDescriptor* inline_map =
      Current().pool->FindFieldByName("hivt.v1.HdMap.av2_map_json");
  ASSERT_NE(inline_map, nullptr);
  pb::FileDescriptorProto file = FileOf(*inline_map->file());
  MutableField(file, *inline_map).clear_oneof_index();
  EXPECT_THAT(BreakingChanges(Baseline(), *CurrentWith(file)),
              ElementsAre("hivt.v1.HdMap.av2_map_json (1): oneof source now none"));
}

TEST(BreakingChangesTest, ReportsARemovedEnumValue) {
  const pb::EnumDescriptor* city = Current().pool->FindEnumTypeByName("hivt.v1.City");
  ASSERT_NE(city, nullptr);
  pb::FileDescriptorProto file = FileOf(*city->file());
  file.mutable_enum_type(city->index())
      ->mutable_value()
      ->DeleteSubrange(city->FindValueByName("CITY_MIAMI")->index(), 1);
  EXPECT_THAT(BreakingChanges(Baseline(), *CurrentWith(file)),
              ElementsAre("hivt.v1.City value 3: CITY_MIAMI gone"));
}

TEST(BreakingChangesTest, ReportsARemovedMethod) {
  const pb::ServiceDescriptor* maps = Current().pool->FindServiceByName("hivt.v1.MapService");
  ASSERT_NE(maps, nullptr);
  pb::FileDescriptorProto file = FileOf(*maps->file());
  file.mutable_service(maps->index())
      ->mutable_method()
      ->DeleteSubrange(maps->FindMethodByName("LoadRegion")->index(), 1);
  EXPECT_THAT(BreakingChanges(Baseline(), *CurrentWith(file)),
              ElementsAre("hivt.v1.MapService.LoadRegion: gone"));
}

TEST(BreakingChangesTest, ReportsAMethodMadeStreaming) {
  const pb::MethodDescriptor* predict =
      Current().pool->FindMethodByName("hivt.v1.PredictionService.Predict");
  ASSERT_NE(predict, nullptr);
  pb::FileDescriptorProto file = FileOf(*predict->service()->file());
  file.mutable_service(predict->service()->index())
      ->mutable_method(predict->index())
      ->set_server_streaming(true);
  EXPECT_THAT(BreakingChanges(Baseline(), *CurrentWith(file)),
              ElementsAre("hivt.v1.PredictionService.Predict: response hivt.v1.PredictResponse "
                          "now stream hivt.v1.PredictResponse"));
}

// "<path>.<number>" for each unknown field of `message` and of the messages inside it, with the
// path from the outermost message ("PredictResponse.scenes[0].10").
void CollectUnknownFields(const pb::Message& message, const std::string& path,
                          std::vector<std::string>& found) {
  const pb::Reflection& reflection = *message.GetReflection();
  const pb::UnknownFieldSet& unknown = reflection.GetUnknownFields(message);
  for (int i = 0; i < unknown.field_count(); ++i) {
    found.push_back(absl::StrCat(path, ".", unknown.field(i).number()));
  }
  std::vector<const pb::FieldDescriptor*> fields;
  reflection.ListFields(message, &fields);
  for (const pb::FieldDescriptor* field : fields) {
    if (field->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE) continue;
    const std::string field_path = absl::StrCat(path, ".", field->name());
    if (!field->is_repeated()) {
      CollectUnknownFields(reflection.GetMessage(message, field), field_path, found);
      continue;
    }
    for (int i = 0; i < reflection.FieldSize(message, field); ++i) {
      CollectUnknownFields(reflection.GetRepeatedMessage(message, field, i),
                           absl::StrCat(field_path, "[", i, "]"), found);
    }
  }
}

// What a program built on the baseline protos reads from the bytes of a current message.
template <typename Message>
struct BaselineReading {
  std::vector<std::string> unknown_fields;
  // The fields it knows, serialised again and parsed as the current type.
  Message known;
};

template <typename Message>
BaselineReading<Message> ReadUnderBaseline(const Message& message) {
  BaselineReading<Message> reading;
  const pb::Descriptor* type =
      Baseline().pool->FindMessageTypeByName(Message::descriptor()->full_name());
  if (type == nullptr) {
    ADD_FAILURE() << Message::descriptor()->full_name() << " is not in the baseline";
    return reading;
  }
  pb::DynamicMessageFactory factory(Baseline().pool.get());
  std::unique_ptr<pb::Message> old(factory.GetPrototype(type)->New());
  EXPECT_TRUE(old->ParseFromString(message.SerializeAsString())) << type->full_name();
  CollectUnknownFields(*old, type->name(), reading.unknown_fields);
  old->DiscardUnknownFields();
  EXPECT_TRUE(reading.known.ParseFromString(old->SerializeAsString())) << type->full_name();
  return reading;
}

void ExpectEqual(const pb::Message& actual, const pb::Message& expected) {
  pb::util::MessageDifferencer differencer;
  std::string differences;
  differencer.ReportDifferencesToString(&differences);
  EXPECT_TRUE(differencer.Compare(actual, expected)) << differences;
}

// A Predict answer with every field set, those added since the baseline (mode_id, map) included.
v1::PredictResponse AnswerWithEveryField() {
  v1::PredictResponse answer;
  answer.set_model_name("hivt64-hd");
  answer.set_model_version("2");
  answer.set_model_trained(true);
  v1::SceneForecast& scene = *answer.add_scenes();
  scene.set_scene_id("scene-1");
  scene.set_map_source_used(v1::MAP_SOURCE_OSM);
  scene.set_fallback(true);
  scene.set_fallback_reason("hd map requested but absent; osm");
  scene.add_not_forecast_track_ids("parked");
  scene.mutable_timings()->set_total_seconds(0.25);
  scene.set_map_version("osm:PIT@2 sha256:0123456789ab");
  scene.mutable_model()->set_name("hivt64-osm");
  scene.mutable_model()->set_version("2");
  scene.mutable_model()->set_trained(true);
  v1::MapUsed& map = *scene.mutable_map();
  map.set_source(v1::MAP_SOURCE_OSM);
  map.set_name("PIT");
  map.set_version(2);
  map.set_content_id("sha256:" + std::string(64, 'a'));
  map.set_region("PIT");
  v1::AgentForecast& agent = *scene.add_agents();
  agent.set_track_id("focal");
  agent.set_heading_rad(0.5);
  for (uint32_t mode_id = 1; mode_id <= 2; ++mode_id) {
    v1::Trajectory& trajectory = *agent.add_trajectories();
    trajectory.set_probability(mode_id == 1 ? 0.75 : 0.25);
    trajectory.set_mode_id(mode_id);
    v1::TrajectoryPoint& point = *trajectory.add_points();
    point.set_x(10.0 * mode_id);
    point.set_y(-5.0);
    point.set_scale_longitudinal_m(0.5);
    point.set_scale_lateral_m(0.25);
  }
  return answer;
}

TEST(WireCompatibilityTest, TodaysAnswerParsesUnderTheBaselineWithOnlyTheNewFieldsUnknown) {
  const v1::PredictResponse answer = AnswerWithEveryField();
  const BaselineReading<v1::PredictResponse> reading = ReadUnderBaseline(answer);
  EXPECT_THAT(reading.unknown_fields,
              UnorderedElementsAre("PredictResponse.scenes[0].10",
                                   "PredictResponse.scenes[0].agents[0].trajectories[0].3",
                                   "PredictResponse.scenes[0].agents[0].trajectories[1].3"))
      << "SceneForecast.map (10) and Trajectory.mode_id (3)";
  v1::PredictResponse without_new_fields = answer;
  without_new_fields.mutable_scenes(0)->clear_map();
  for (v1::Trajectory& trajectory :
       *without_new_fields.mutable_scenes(0)->mutable_agents(0)->mutable_trajectories()) {
    trajectory.clear_mode_id();
  }
  ExpectEqual(reading.known, without_new_fields);
}

TEST(WireCompatibilityTest,
     RequestNamingAMapByContentIdParsesUnderTheBaselineAsAnHdMapWithoutSource) {
  v1::PredictRequest request;
  v1::Scene& scene = *request.add_scenes();
  scene.set_scene_id("scene-1");
  scene.set_city(v1::CITY_PITTSBURGH);
  scene.set_map_source(v1::MAP_SOURCE_HD);
  scene.mutable_hd_map()->set_content_id("sha256:" + std::string(64, 'b'));
  scene.set_horizon_steps(30);
  v1::Agent& agent = *scene.add_agents();
  agent.set_track_id("focal");
  agent.set_object_type(v1::OBJECT_TYPE_VEHICLE);
  agent.set_role(v1::AGENT_ROLE_FOCAL);
  v1::AgentState& state = *agent.add_states();
  state.set_valid(true);
  state.set_x(1.0);
  state.set_heading_rad(0.0);
  const BaselineReading<v1::PredictRequest> reading = ReadUnderBaseline(request);
  EXPECT_THAT(reading.unknown_fields, ElementsAre("PredictRequest.scenes[0].hd_map.3"))
      << "HdMap.content_id (3)";
  v1::PredictRequest without_content_id = request;
  without_content_id.mutable_scenes(0)->mutable_hd_map()->clear_content_id();
  ExpectEqual(reading.known, without_content_id);
  EXPECT_EQ(reading.known.scenes(0).hd_map().source_case(), v1::HdMap::SOURCE_NOT_SET);
}

}  // namespace
}  // namespace hivt
