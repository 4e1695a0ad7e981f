// Writes the predict_request_fuzzer seed corpus: one serialized PredictRequest per bundled real
// scene (no map, all agents asked for), plus the first scene again with its HD map inline. With
// MAX_AGENTS each scene keeps only its first agents and no map: small seeds that libFuzzer can
// mutate fast (scripts/fuzz.sh); ctest replays the whole scenes.
//
//   make_predict_seeds SCENES_DIR OUT_DIR [MAX_AGENTS]
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "hivt/v1/prediction_service.pb.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "scene_request.h"

namespace {

bool Write(const hivt::v1::PredictRequest& request, const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::binary);
  return request.SerializeToOstream(&out);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3 && argc != 4) {
    std::fprintf(stderr, "usage: %s SCENES_DIR OUT_DIR [MAX_AGENTS]\n", argv[0]);
    return 2;
  }
  const int max_agents = argc == 4 ? std::atoi(argv[3]) : 0;
  const std::filesystem::path scenes_dir(argv[1]);
  const std::filesystem::path out_dir(argv[2]);
  std::filesystem::create_directories(out_dir);
  int written = 0;
  for (const auto& entry : std::filesystem::directory_iterator(scenes_dir)) {
    const std::filesystem::path csv = entry.path() / "scenario.csv";
    if (!std::filesystem::exists(csv)) continue;
    absl::StatusOr<hivt::scene::ScenarioFile> scenario = hivt::scene::ReadScenarioCsv(csv);
    if (!scenario.ok()) {
      std::fprintf(stderr, "%s\n", scenario.status().ToString().c_str());
      return 1;
    }
    hivt::client::SceneRequestOptions options;
    options.map_source = hivt::v1::MAP_SOURCE_NONE;
    absl::StatusOr<hivt::v1::Scene> scene = hivt::client::SceneFromScenario(*scenario, options);
    if (!scene.ok()) {
      std::fprintf(stderr, "%s\n", scene.status().ToString().c_str());
      return 1;
    }
    if (max_agents > 0 && scene->agents_size() > max_agents) {
      scene->mutable_agents()->DeleteSubrange(max_agents, scene->agents_size() - max_agents);
    }
    hivt::v1::PredictRequest request;
    *request.add_scenes() = *scene;
    const std::string name = entry.path().filename().string();
    if (!Write(request, out_dir / (name + ".none.pb"))) return 1;
    ++written;
    if (written == 1 && max_agents == 0) {
      options.map_source = hivt::v1::MAP_SOURCE_HD;
      options.map_json = hivt::scene::FindHdMapFile(entry.path()).value();
      absl::StatusOr<hivt::v1::Scene> with_map =
          hivt::client::SceneFromScenario(*scenario, options);
      if (!with_map.ok()) return 1;
      hivt::v1::PredictRequest inline_map;
      *inline_map.add_scenes() = *with_map;
      if (!Write(inline_map, out_dir / (name + ".hd.pb"))) return 1;
      ++written;
    }
  }
  std::printf("wrote %d seeds to %s\n", written, out_dir.string().c_str());
  return written > 0 ? 0 : 1;
}
