// hivt-inspect: what the model sees. Preprocesses a scene with the server's library code and
// writes it in the reference formats of fixtures/preprocess and fixtures/osm, compares two such
// directories with the READMEs' tolerances, draws a scene as SVG, and shows how a Lanelet2 map is
// read (lanelets, lane features, SVG). Results on stdout, errors on stderr (one line naming the
// file); exit 0 ok, 1 failure or mismatch, 2 usage.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <tuple>

#include <CLI/CLI.hpp>
#include <absl/status/status.h>
#include <absl/strings/str_cat.h>

#include "inspect/compare.h"
#include "inspect/lanelet2_inspect.h"
#include "inspect/reference_writer.h"
#include "inspect/scene_source.h"
#include "inspect/scene_svg.h"
#include "map/osm_region.h"
#include "map/region_cache.h"
#include "model/hivt_options.h"
#include "scene/scene_dir.h"
#include "scene/scene_input.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

namespace inspect = hivt::inspect;

// Flags shared by the subcommands that read a scene.
struct SceneFlags {
  std::filesystem::path scene_dir;
  std::filesystem::path scenario;
  std::filesystem::path map;
  std::string map_source = "hd";
  std::filesystem::path osm;
  std::filesystem::path lanelet2;
  double map_radius_m = 100.0;
};

struct PreprocessFlags {
  SceneFlags scene;
  std::filesystem::path out;
  double local_radius_m = hivt::model::HivtOptions{}.local_radius;
};
struct OsmLanesFlags {
  std::filesystem::path osm;
  std::filesystem::path scene_dir;
  std::filesystem::path scenario;
  double radius_m = 125.0;
  std::string name = "osm";
  std::filesystem::path out;
};
struct CompareFlags {
  std::filesystem::path expected;
  std::filesystem::path actual;
  double osm_radius_m = 125.0;
  bool json = false;
};
struct SvgFlags {
  SceneFlags scene;
  std::filesystem::path out;
  int width_px = 1100;
  bool future = false;
};

int Fail(const absl::Status& status) {
  std::cerr << "hivt-inspect: error: " << status.message() << "\n";
  return kExitFailure;
}

void AddSceneFlags(CLI::App* command, SceneFlags* flags) {
  command
      ->add_option("--scene", flags->scene_dir,
                   "scene directory: scenario.csv and log_map_archive_*.json")
      ->required();
  command->add_option("--scenario", flags->scenario,
                      "scenario CSV (default: <scene>/scenario.csv)");
  command->add_option("--map", flags->map,
                      "HD map JSON (default: the log_map_archive_*.json in <scene>)");
  command->add_option("--map-source", flags->map_source, "map: hd, osm, lanelet2 or none")
      ->capture_default_str()
      ->check(CLI::IsMember({"hd", "osm", "lanelet2", "none"}));
  command->add_option("--osm", flags->osm, "OSM file (.osm, .osm.pbf, ...) for --map-source osm");
  command->add_option("--lanelet2", flags->lanelet2,
                      "Lanelet2 map (.osm) for --map-source lanelet2, in the scene's city frame");
  command
      ->add_option("--map-radius", flags->map_radius_m,
                   "receptive field in metres (docs/spec/preprocessing.md 7.4)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
}

inspect::SceneSourceOptions SourceOptions(const SceneFlags& flags) {
  inspect::SceneSourceOptions options;
  options.scene_dir = flags.scene_dir;
  options.scenario_file = flags.scenario;
  options.hd_map_file = flags.map;
  options.map_source = *hivt::scene::MapSourceFromName(flags.map_source);  // checked by CLI11
  options.osm_file = flags.osm;
  options.lanelet2_file = flags.lanelet2;
  options.map_radius_m = flags.map_radius_m;
  return options;
}

void PrintSummary(const inspect::WriteSummary& summary) {
  for (const std::string& fact : summary.facts) std::cout << fact << "\n";
  for (const std::filesystem::path& file : summary.files)
    std::cout << "wrote " << file.string() << "\n";
}

int RunPreprocess(const PreprocessFlags& flags) {
  absl::StatusOr<std::unique_ptr<inspect::LoadedScene>> scene =
      inspect::LoadScene(SourceOptions(flags.scene));
  if (!scene.ok()) return Fail(scene.status());
  inspect::PreprocessWriteOptions options;
  options.local_radius_m = flags.local_radius_m;
  absl::StatusOr<inspect::WriteSummary> summary =
      inspect::WritePreprocessReference(**scene, flags.out, options);
  if (!summary.ok()) return Fail(summary.status());
  PrintSummary(*summary);
  return kExitOk;
}

int RunOsmLanes(const OsmLanesFlags& flags) {
  const std::filesystem::path scenario_path =
      flags.scenario.empty() ? flags.scene_dir / hivt::scene::kScenarioFileName : flags.scenario;
  absl::StatusOr<hivt::scene::ScenarioFile> scenario = hivt::scene::ReadScenarioCsv(scenario_path);
  if (!scenario.ok()) return Fail(scenario.status());
  absl::StatusOr<hivt::map::OsmLanes> lanes = hivt::map::LoadOsmLanesInCity(
      flags.osm, scenario->scene.region, hivt::map::RegionCacheOptions().region.lanes);
  if (!lanes.ok()) return Fail(lanes.status());
  inspect::OsmWriteOptions options;
  options.name = flags.name;
  options.radius_m = flags.radius_m;
  absl::StatusOr<inspect::WriteSummary> summary = inspect::WriteOsmReference(
      *lanes, inspect::AgentsNow(*scenario), flags.osm, flags.out, options);
  if (!summary.ok()) return Fail(summary.status());
  PrintSummary(*summary);
  return kExitOk;
}

int RunCompare(const CompareFlags& flags) {
  inspect::CompareOptions options;
  options.osm_radius_m = flags.osm_radius_m;
  absl::StatusOr<inspect::CompareReport> report =
      inspect::CompareDirectories(flags.expected, flags.actual, options);
  if (!report.ok()) return Fail(report.status());
  std::cout << (flags.json ? inspect::FormatReportJson(*report) : inspect::FormatReport(*report));
  if (!report->ok()) {
    std::cerr << "hivt-inspect: " << report->num_mismatches() << " mismatches between "
              << flags.expected.string() << " and " << flags.actual.string() << "\n";
    return kExitFailure;
  }
  return kExitOk;
}

int RunLanelet2(const inspect::Lanelet2InspectOptions& options,
                const std::filesystem::path& out_dir) {
  absl::StatusOr<inspect::WriteSummary> summary = inspect::InspectLanelet2(options, out_dir);
  if (!summary.ok()) return Fail(summary.status());
  PrintSummary(*summary);
  return kExitOk;
}

int RunSvg(const SvgFlags& flags) {
  absl::StatusOr<std::unique_ptr<inspect::LoadedScene>> scene =
      inspect::LoadScene(SourceOptions(flags.scene));
  if (!scene.ok()) return Fail(scene.status());
  inspect::SvgOptions options;
  options.width_px = flags.width_px;
  options.show_future = flags.future;
  const std::string svg = inspect::RenderSceneSvg(**scene, options);
  std::ofstream out(flags.out);
  out << svg;
  out.close();
  if (!out) return Fail(absl::PermissionDeniedError(flags.out.string() + ": cannot write"));
  std::cout << "wrote " << flags.out.string() << " (" << (*scene)->encoded.num_nodes << " nodes, "
            << (*scene)->encoded.lane_segments.size() << " lane segments)\n";
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "hivt-inspect: what the model sees. Runs the server's preprocessing on a scene directory and "
      "writes, compares or draws the result in the reference formats of shared/fixtures."};
  app.set_version_flag("--version", std::string("hivt-inspect ") + HIVT_VERSION);
  app.require_subcommand(1);

  PreprocessFlags preprocess;
  CLI::App* preprocess_cmd = app.add_subcommand(
      "preprocess",
      "write agents.csv, agent_steps.csv, future.csv, lanes.csv, aa_steps.csv and meta.json "
      "(fixtures/preprocess/README.md)");
  AddSceneFlags(preprocess_cmd, &preprocess.scene);
  preprocess_cmd
      ->add_option(
          "--local-radius", preprocess.local_radius_m,
          "agent-agent radius of the model, for aa_steps.csv (docs/spec/preprocessing.md 6.2)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  preprocess_cmd->add_option("--out", preprocess.out, "output directory")->required();

  OsmLanesFlags osm_lanes;
  CLI::App* osm_cmd = app.add_subcommand(
      "osm-lanes", "write lanes_<name>.csv and markers_<name>.csv (fixtures/osm/README.md)");
  osm_cmd->add_option("--osm", osm_lanes.osm, "OSM file (.osm, .osm.bz2, .osm.gz, .osm.pbf)")
      ->required();
  osm_cmd->add_option("--scene", osm_lanes.scene_dir, "scene directory holding scenario.csv")
      ->required();
  osm_cmd->add_option("--scenario", osm_lanes.scenario,
                      "scenario CSV (default: <scene>/scenario.csv)");
  osm_cmd
      ->add_option("--radius", osm_lanes.radius_m,
                   "keep segments starting strictly closer to an agent now (metres)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  osm_cmd->add_option("--name", osm_lanes.name, "source name in the file names")
      ->capture_default_str();
  osm_cmd->add_option("--out", osm_lanes.out, "output directory")->required();

  CompareFlags compare;
  CLI::App* compare_cmd = app.add_subcommand(
      "compare",
      "compare two directories in the reference formats with the READMEs' tolerances; exit 1 on "
      "a mismatch");
  compare_cmd->add_option("--expected", compare.expected, "reference directory")->required();
  compare_cmd->add_option("--actual", compare.actual, "directory to check")->required();
  compare_cmd
      ->add_option("--radius", compare.osm_radius_m,
                   "OSM lanes: receptive field the files were selected with (metres)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  compare_cmd->add_flag("--json", compare.json, "print a JSON report instead of the table");

  SvgFlags svg;
  CLI::App* svg_cmd = app.add_subcommand(
      "svg", "draw the scene as the model sees it: lanes, agents by class, histories, field");
  AddSceneFlags(svg_cmd, &svg.scene);
  svg_cmd->add_option("--out", svg.out, "SVG file to write")->required();
  svg_cmd->add_option("--width", svg.width_px, "image width in pixels")
      ->capture_default_str()
      ->check(CLI::Range(200, 10000));
  svg_cmd->add_flag("--future", svg.future, "also draw the ground-truth futures (dashed)");

  inspect::Lanelet2InspectOptions lanelet2;
  std::filesystem::path lanelet2_out;
  CLI::App* lanelet2_cmd = app.add_subcommand(
      "lanelet2",
      "read a Lanelet2 map as the server does: write lanelets.csv, lane_features.csv (lanes.csv "
      "of fixtures/preprocess with lanelet ids) and map.svg, and print what was read");
  lanelet2_cmd->add_option("--map", lanelet2.map_file, "Lanelet2 map (.osm)")->required();
  lanelet2_cmd->add_option(
      "--scene", lanelet2.scenario_file,
      "scenario CSV: read the map in its city frame and write the lane features of that scene "
      "(default: the whole map in its own frame)");
  lanelet2_cmd
      ->add_option("--map-radius", lanelet2.map_radius_m,
                   "receptive field in metres with --scene (docs/spec/preprocessing.md 7.4)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  lanelet2_cmd->add_option("--width", lanelet2.width_px, "map.svg width in pixels")
      ->capture_default_str()
      ->check(CLI::Range(200, 10000));
  lanelet2_cmd->add_option("--out", lanelet2_out, "output directory")->required();

  try {
    app.parse(argc, argv);
    for (SceneFlags* flags : {&preprocess.scene, &svg.scene}) {
      for (const auto& [source, file, flag] :
           {std::tuple("osm", &flags->osm, "--osm"),
            std::tuple("lanelet2", &flags->lanelet2, "--lanelet2")}) {
        if (flags->map_source == source && file->empty()) {
          throw CLI::ValidationError(flag, absl::StrCat("required with --map-source ", source));
        }
        if (flags->map_source != source && !file->empty()) {
          throw CLI::ValidationError(flag, absl::StrCat("only with --map-source ", source));
        }
      }
    }
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  if (preprocess_cmd->parsed()) return RunPreprocess(preprocess);
  if (osm_cmd->parsed()) return RunOsmLanes(osm_lanes);
  if (compare_cmd->parsed()) return RunCompare(compare);
  if (svg_cmd->parsed()) return RunSvg(svg);
  if (lanelet2_cmd->parsed()) return RunLanelet2(lanelet2, lanelet2_out);
  return kExitUsage;
}
