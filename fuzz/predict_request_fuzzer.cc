// Serialized PredictRequest bytes through everything the server does before the model: parsing,
// the wire checks and frames of FromProto, validation against the default limits, the inline HD
// map, and preprocessing into model tensors.
#include <memory>
#include <vector>

#include "fuzz_target.h"
#include "hivt/v1/prediction_service.pb.h"
#include "map/hd_map_loader.h"
#include "scene/preprocess.h"
#include "scene/validation.h"
#include "service/proto_convert.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  hivt::v1::PredictRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  absl::StatusOr<std::vector<hivt::scene::SceneInput>> scenes =
      hivt::service::FromProto(request, nullptr);
  if (!scenes.ok()) return 0;
  if (!hivt::scene::ValidateScenes(*scenes, hivt::scene::ValidationLimits()).ok()) return 0;
  for (const hivt::scene::SceneInput& scene : *scenes) {
    std::unique_ptr<hivt::map::HdMap> map;
    if (!scene.hd_map_json.empty()) {
      absl::StatusOr<hivt::map::HdMap> parsed = hivt::map::ParseHdMapJson(scene.hd_map_json);
      if (parsed.ok()) map = std::make_unique<hivt::map::HdMap>(*std::move(parsed));
    }
    (void)hivt::scene::PreprocessScene(scene, map ? &map->index : nullptr,
                                       hivt::scene::PreprocessOptions());
  }
  return 0;
}
