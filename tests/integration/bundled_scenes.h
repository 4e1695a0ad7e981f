// The bundled scenes of data/scenes as Predict scenes, for the integration tests.
#pragma once

#include <string>

#include <absl/status/statusor.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "hivt/v1/prediction_service.pb.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"

namespace hivt {

// data/scenes/<name> without its map (map source NONE), every agent's history.
inline v1::Scene BundledSceneWithoutMap(const std::string& name) {
  absl::StatusOr<scene::ScenarioFile> scenario =
      scene::ReadScenarioCsv(SourceDir() / "data/scenes" / name / "scenario.csv");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  client::SceneRequestOptions options;
  options.map_source = v1::MAP_SOURCE_NONE;
  absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
  EXPECT_TRUE(scene.ok()) << scene.status();
  return scene.ok() ? *scene : v1::Scene();
}

}  // namespace hivt
