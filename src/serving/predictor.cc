#include "serving/predictor.h"

namespace hivt::serving {

absl::StatusOr<std::vector<scene::SceneForecast>> Predictor::Predict(
    const std::vector<scene::SceneInput>& scenes) {
  std::vector<std::unique_ptr<PreparedScene>> prepared;
  prepared.reserve(scenes.size());
  for (const scene::SceneInput& input : scenes) {
    absl::StatusOr<std::unique_ptr<PreparedScene>> one = Prepare(input, absl::InfiniteFuture());
    if (!one.ok()) return one.status();
    prepared.push_back(*std::move(one));
  }
  return RunBatch(std::move(prepared));
}

}  // namespace hivt::serving
