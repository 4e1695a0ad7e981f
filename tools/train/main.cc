// hivt-train: trains HiVT on scene directories (scenario.csv + log_map_archive_*.json, the
// format hivt-client and hivt-inspect read) with map source HD, OSM or none; checkpoints every
// epoch, resumes, validates on held-out scenes and keeps the best weights with a model card.
// The splits go by log, never by window: a log whose scenes appear in two of --train, --val and
// --test is refused. Exit 0 when every epoch ran, 1 on failure, 2 on usage errors (a log in two
// splits included).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <absl/strings/ascii.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_split.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "geo/city_frame.h"
#include "map/hd_map_loader.h"
#include "map/hd_map_store.h"
#include "map/osm_region.h"
#include "map/region_cache.h"
#include "model/model_card.h"
#include "model/runtime.h"
#include "model/tensor_dict.h"
#include "scene/preprocess.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "scene/scene_input.h"
#include "training/trainer.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

struct Flags {
  std::vector<std::filesystem::path> train_dirs;
  std::vector<std::filesystem::path> val_dirs;
  std::vector<std::filesystem::path> test_dirs;  // only checked against the other two
  std::string map_source = "hd";
  std::vector<std::string> osm_files;  // CITY=FILE
  double map_radius_m = 100.0;
  std::filesystem::path out_dir;
  std::filesystem::path init_weights;
  bool resume = false;
  std::string select_by = "all";
  std::string name;  // the model's name in its card; empty: the output directory's name
  std::string version = "1";
  std::string commit;  // the tree that trains (scripts/train-defaults.sh passes git's)
  int threads = 0;     // libtorch intra-op threads (model::ConfigureRuntime); 0 keeps the default
  hivt::model::HivtOptions model;
  hivt::training::TrainerOptions training;
};

// Scene directories: a directory with a scenario.csv, or every such directory directly below it.
absl::StatusOr<std::vector<std::filesystem::path>> SceneDirs(
    const std::vector<std::filesystem::path>& roots) {
  std::vector<std::filesystem::path> dirs;
  for (const std::filesystem::path& root : roots) {
    HIVT_ASSIGN_OR_RETURN(const std::vector<std::filesystem::path> found,
                          hivt::scene::FindSceneDirs(root, /*max_depth=*/1));
    dirs.insert(dirs.end(), found.begin(), found.end());
  }
  return dirs;
}

// The log named by a scene directory's own files and name: meta.json's "log" (written for
// synthetic scenes: the log whose map they were drawn on), else its "scene" (nuScenes), else the
// directory's name without a window suffix `_sNNN` / `_wNNN` (an AV2 sensor window or a nuScenes
// window; an AV2 scenario is its own log).
std::string LogOfDirectory(const std::filesystem::path& dir) {
  std::ifstream in(dir / "meta.json");
  if (in) {
    const nlohmann::json meta = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
    for (const char* key : {"log", "scene"}) {
      if (meta.is_object() && meta.contains(key) && meta[key].is_string() &&
          !meta[key].get<std::string>().empty()) {
        return meta[key].get<std::string>();
      }
    }
  }
  std::filesystem::path normal = dir.lexically_normal();
  if (normal.filename().empty()) normal = normal.parent_path();
  std::string name = normal.filename().string();
  const size_t mark = name.rfind('_');
  const bool window = mark != std::string::npos && mark + 2 < name.size() &&
                      (name[mark + 1] == 's' || name[mark + 1] == 'w') &&
                      std::all_of(name.begin() + static_cast<std::ptrdiff_t>(mark + 2), name.end(),
                                  [](char c) { return absl::ascii_isdigit(c); });
  if (window) name.resize(mark);
  return name;
}

// The log a scene comes from, which decides its split (models/split-*.txt). A scene without
// meta.json whose map archive is a link (hivt-synth-traffic links the map it drew on) belongs to
// the log of the directory the link points into; otherwise LogOfDirectory.
std::string LogOfScene(const std::filesystem::path& dir) {
  std::error_code error;
  if (!std::filesystem::exists(dir / "meta.json", error)) {
    const absl::StatusOr<std::filesystem::path> map = hivt::scene::FindHdMapFile(dir);
    if (map.ok() && std::filesystem::is_symlink(*map, error)) {
      const std::filesystem::path target = std::filesystem::canonical(*map, error);
      if (!error) return LogOfDirectory(target.parent_path());
    }
  }
  return LogOfDirectory(dir);
}

struct SplitScenes {
  const char* flag;
  std::vector<std::filesystem::path> dirs;
};

// Every log in at most one split; otherwise a message naming the first log found in two, and one
// scene of it in each.
std::optional<std::string> LogInTwoSplits(const std::vector<SplitScenes>& splits) {
  std::map<std::string, std::pair<const char*, std::filesystem::path>> first;  // by log
  for (const SplitScenes& split : splits) {
    for (const std::filesystem::path& dir : split.dirs) {
      const std::string log = LogOfScene(dir);
      const auto [it, inserted] = first.try_emplace(log, split.flag, dir);
      if (!inserted && it->second.first != split.flag) {
        return absl::StrCat("log ", log, ": scenes in ", it->second.first, " (",
                            it->second.second.string(), ") and ", split.flag, " (", dir.string(),
                            "); a log, with all its windows and the scenes drawn on its map, "
                            "belongs to one split");
      }
    }
  }
  return std::nullopt;
}

nlohmann::json SortedLogs(const std::vector<std::filesystem::path>& dirs) {
  std::set<std::string> logs;
  for (const std::filesystem::path& dir : dirs) logs.insert(LogOfScene(dir));
  return nlohmann::json(std::vector<std::string>(logs.begin(), logs.end()));
}

// The region of `city` from its --osm file, read once per city.
class OsmRegions {
 public:
  explicit OsmRegions(const std::map<std::string, std::filesystem::path>& files) : files_(files) {}

  absl::StatusOr<std::shared_ptr<const hivt::map::MapRegion>> Of(
      const std::string& code, const std::filesystem::path& scene_dir) {
    std::shared_ptr<const hivt::map::MapRegion>& region = regions_[code];
    if (region) return region;
    const auto file = files_.find(code);
    if (file == files_.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(scene_dir.string(), ": city ", code, " has no --osm ", code, "=FILE"));
    }
    // The lanes as the server's region cache builds them.
    HIVT_ASSIGN_OR_RETURN(const hivt::geo::CityFrameParams frame,
                          hivt::geo::FindAv2CityFrame(code));
    HIVT_ASSIGN_OR_RETURN(region, hivt::map::LoadOsmRegion(file->second, code, frame,
                                                           hivt::map::RegionCacheOptions().region));
    return region;
  }

 private:
  const std::map<std::string, std::filesystem::path>& files_;
  std::map<std::string, std::shared_ptr<const hivt::map::MapRegion>> regions_;  // by city code
};

// The scenes of `dirs`, preprocessed on the lanes the server would give them: the scene's own HD
// map, its city's OSM region or none. With OSM, a scene that no road of its region reaches is
// counted in `uncovered` and left out: there is nothing to learn about OSM maps there.
absl::StatusOr<std::vector<hivt::training::TrainingScene>> LoadScenes(
    const std::vector<std::filesystem::path>& dirs, const Flags& flags, OsmRegions& osm_regions,
    int* uncovered) {
  const hivt::scene::MapSource map_source =
      *hivt::scene::MapSourceFromName(flags.map_source);  // checked by CLI11
  hivt::scene::PreprocessOptions preprocess;
  preprocess.map_radius_m = flags.map_radius_m;
  std::vector<hivt::training::TrainingScene> scenes;
  for (const std::filesystem::path& dir : dirs) {
    const std::filesystem::path scenario_file = dir / hivt::scene::kScenarioFileName;
    HIVT_ASSIGN_OR_RETURN(const hivt::scene::ScenarioFile scenario,
                          hivt::scene::ReadScenarioCsv(scenario_file));
    std::optional<hivt::map::HdMap> hd_map;
    std::shared_ptr<const hivt::map::MapRegion> osm_region;
    const hivt::map::LaneIndex* lanes = nullptr;
    if (map_source == hivt::scene::MapSource::kHd) {
      HIVT_ASSIGN_OR_RETURN(const std::filesystem::path map_file, hivt::scene::FindHdMapFile(dir));
      // The lanes as the server's map store builds them.
      HIVT_ASSIGN_OR_RETURN(hd_map,
                            hivt::map::LoadHdMapFile(map_file, hivt::map::HdMapStoreOptions().map));
      lanes = &hd_map->index;
    } else if (map_source == hivt::scene::MapSource::kOsm) {
      HIVT_ASSIGN_OR_RETURN(osm_region, osm_regions.Of(scenario.scene.region, dir));
      lanes = &osm_region->index;
    }
    const hivt::scene::GroundTruth truth{scenario.futures, scenario.object_categories};
    absl::StatusOr<hivt::scene::EncodedScene> encoded =
        hivt::scene::PreprocessScene(scenario.scene, lanes, preprocess, truth);
    if (!encoded.ok()) {
      return absl::Status(encoded.status().code(),
                          absl::StrCat(scenario_file.string(), ": ", encoded.status().message()));
    }
    if (map_source == hivt::scene::MapSource::kOsm && encoded->lane_segments.empty()) {
      ++*uncovered;
      continue;
    }
    scenes.push_back(
        hivt::training::MakeTrainingScene(dir.filename().string(), *std::move(encoded), scenario));
  }
  return scenes;
}

std::string Duration(double seconds) {
  const int total = static_cast<int>(std::lround(seconds));
  return total >= 3600 ? absl::StrFormat("%d:%02d:%02d", total / 3600, total / 60 % 60, total % 60)
                       : absl::StrFormat("%d:%02d", total / 60, total % 60);
}

// One line, rewritten in place on a terminal; every tenth of the epoch otherwise.
class ProgressBar {
 public:
  ProgressBar() : tty_(isatty(STDERR_FILENO) != 0) {}
  void Update(const hivt::training::StepProgress& p, int epochs_left_after) {
    const double per_step = p.epoch_seconds / p.step;
    const double epoch_left = per_step * (p.steps - p.step);
    const double total_left = epoch_left + per_step * p.steps * epochs_left_after;
    constexpr int kWidth = 24;
    const int filled = kWidth * p.step / p.steps;
    const std::string line = absl::StrFormat(
        "epoch %d/%d [%s%s] %d/%d loss %.3f %.2f s/step ETA epoch %s, all %s", p.epoch, p.epochs,
        std::string(filled, '#'), std::string(kWidth - filled, '-'), p.step, p.steps, p.mean_loss,
        per_step, Duration(epoch_left), Duration(total_left));
    if (tty_) {
      std::cerr << "\r" << line << "\033[K" << std::flush;
    } else if (p.step == p.steps || p.step * 10 / p.steps != (p.step - 1) * 10 / p.steps) {
      std::cerr << line << "\n";
    }
  }
  void EndEpoch() {
    if (tty_) std::cerr << "\n";
  }

 private:
  bool tty_;
};

nlohmann::json SummaryJson(const hivt::scene::MetricSummary& s) {
  return {{"count", s.count},
          {"min_ade_m", s.min_ade_m},
          {"min_fde_m", s.min_fde_m},
          {"miss_rate", s.miss_rate},
          {"brier_min_fde_m", s.brier_min_fde_m}};
}

const hivt::scene::MetricSummary& Selected(const hivt::training::ValidationMetrics& metrics,
                                           const std::string& group) {
  if (group == "focal") return metrics.focal;
  if (group == "scored") return metrics.scored;
  if (group == "vehicles") return metrics.vehicles;
  return metrics.all_eligible;
}

std::string CsvRow(const hivt::training::EpochReport& r) {
  std::string row = absl::StrFormat("%d,%.6g,%d,%.6f,%.6f,%.6f", r.epoch, r.learning_rate, r.steps,
                                    r.train_loss, r.train_regression, r.train_classification);
  if (r.validation) {
    const hivt::training::ValidationMetrics& v = *r.validation;
    absl::StrAppendFormat(&row, ",%.6f,%.6f,%.6f", v.loss, v.regression, v.classification);
    for (const hivt::scene::MetricSummary* s :
         {&v.focal, &v.scored, &v.all_eligible, &v.vehicles}) {
      absl::StrAppendFormat(&row, ",%d,%.4f,%.4f,%.4f,%.4f", s->count, s->min_ade_m, s->min_fde_m,
                            s->miss_rate, s->brier_min_fde_m);
    }
  } else {
    row += std::string(3 + 4 * 5, ',');
  }
  absl::StrAppendFormat(&row, ",%.1f\n", r.seconds);
  return row;
}

constexpr const char* kCsvHeader =
    "epoch,learning_rate,steps,train_loss,train_regression,train_classification,val_loss,"
    "val_regression,val_classification,"
    "focal_count,focal_min_ade6,focal_min_fde6,focal_mr6,focal_brier_min_fde6,"
    "scored_count,scored_min_ade6,scored_min_fde6,scored_mr6,scored_brier_min_fde6,"
    "all_count,all_min_ade6,all_min_fde6,all_mr6,all_brier_min_fde6,"
    "vehicles_count,vehicles_min_ade6,vehicles_min_fde6,vehicles_mr6,vehicles_brier_min_fde6,"
    "seconds\n";

int Run(const Flags& flags) {
  std::map<std::string, std::filesystem::path> osm_by_city;
  for (const std::string& entry : flags.osm_files) {
    const std::vector<std::string> parts = absl::StrSplit(entry, absl::MaxSplits('=', 1));
    if (parts.size() != 2 || parts[0].empty() || parts[1].empty()) {
      std::cerr << "error: --osm " << entry << ": expected CITY=FILE\n";
      return kExitUsage;
    }
    osm_by_city[parts[0]] = parts[1];
  }
  std::vector<SplitScenes> splits;
  for (const auto& [flag, roots] : {std::pair{"--train", &flags.train_dirs},
                                    {"--val", &flags.val_dirs},
                                    {"--test", &flags.test_dirs}}) {
    absl::StatusOr<std::vector<std::filesystem::path>> dirs = SceneDirs(*roots);
    if (!dirs.ok()) {
      std::cerr << "error: " << flag << " " << dirs.status().message() << "\n";
      return kExitFailure;
    }
    splits.push_back({flag, *std::move(dirs)});
  }
  if (const std::optional<std::string> shared = LogInTwoSplits(splits)) {
    std::cerr << "error: " << *shared << "\n";
    return kExitUsage;
  }
  if (splits[0].dirs.empty()) {
    std::cerr << "error: no scene directory (with a scenario.csv) under the --train paths\n";
    return kExitFailure;
  }
  OsmRegions osm_regions(osm_by_city);
  int train_uncovered = 0, val_uncovered = 0;
  absl::StatusOr<std::vector<hivt::training::TrainingScene>> train =
      LoadScenes(splits[0].dirs, flags, osm_regions, &train_uncovered);
  absl::StatusOr<std::vector<hivt::training::TrainingScene>> val =
      train.ok() ? LoadScenes(splits[1].dirs, flags, osm_regions, &val_uncovered) : train;
  if (!train.ok() || !val.ok()) {
    std::cerr << "error: " << (train.ok() ? val : train).status().ToString() << "\n";
    return kExitFailure;
  }
  if (train->empty()) {
    std::cerr << "error: no training scene is covered by the --osm regions\n";
    return kExitFailure;
  }
  std::cout << absl::StrFormat("data: %d training scenes, %d validation scenes, map source %s\n",
                               train->size(), val->size(), flags.map_source);
  if (train_uncovered + val_uncovered > 0) {
    std::cout << absl::StrFormat(
        "data: left out %d training and %d validation scenes that no OSM region covers\n",
        train_uncovered, val_uncovered);
  }

  hivt::model::TensorDict initial;
  if (!flags.init_weights.empty()) {
    absl::StatusOr<hivt::model::TensorDict> loaded =
        hivt::model::LoadTensorDict(flags.init_weights);
    if (!loaded.ok()) {
      std::cerr << "error: " << loaded.status().ToString() << "\n";
      return kExitFailure;
    }
    initial = *std::move(loaded);
  }
  absl::StatusOr<std::unique_ptr<hivt::training::Trainer>> trainer =
      hivt::training::Trainer::Create(flags.model, flags.training,
                                      flags.init_weights.empty() ? nullptr : &initial);
  if (!trainer.ok()) {
    std::cerr << "error: " << trainer.status().ToString() << "\n";
    return kExitFailure;
  }
  const std::filesystem::path last = flags.out_dir / "last";
  const std::filesystem::path csv = flags.out_dir / "metrics.csv";
  const std::filesystem::path card_path = flags.out_dir / "card.json";
  double best = std::numeric_limits<double>::infinity();
  nlohmann::json previous_card;
  if (flags.resume && std::filesystem::exists(last / "trainer.json")) {
    if (absl::Status status = (*trainer)->LoadCheckpoint(last); !status.ok()) {
      std::cerr << "error: " << status.ToString() << "\n";
      return kExitFailure;
    }
    std::ifstream in(card_path);
    previous_card = nlohmann::json::parse(in, nullptr, false);
    if (previous_card.is_object() && previous_card.contains("best")) {
      best = previous_card["best"].value("value", best);
    }
    std::cout << "resumed after epoch " << (*trainer)->epochs_done() << " from " << last << "\n";
  } else {
    std::filesystem::create_directories(flags.out_dir);
    std::ofstream(csv, std::ios::trunc) << kCsvHeader;
  }

  // What the model directory says of itself (docs/model-card.md); the sections below add the
  // training settings, the data and the validation history.
  hivt::model::ModelCard identity;
  identity.name = flags.name.empty() ? flags.out_dir.filename().string() : flags.name;
  identity.version = flags.version;
  identity.trained = true;
  identity.model = flags.model;
  identity.map_source = flags.map_source;
  identity.commit = flags.commit;
  const std::filesystem::path best_weights = flags.out_dir / "best_weights.pt";
  if (flags.resume && std::filesystem::exists(best_weights)) {
    absl::StatusOr<std::string> digest = hivt::FileSha256Hex(best_weights);
    if (digest.ok()) identity.weights_sha256 = *std::move(digest);
  }
  nlohmann::json card = {
      {"training",
       {{"epochs", flags.training.epochs},
        {"batch_size", flags.training.batch_size},
        {"learning_rate", flags.training.learning_rate},
        {"weight_decay", flags.training.weight_decay},
        {"cosine_epochs", flags.training.cosine_epochs},
        {"location_loss",
         flags.training.location_loss == hivt::training::LocationLoss::kL1 ? "l1" : "nll"},
        {"clip_grad_norm", flags.training.clip_grad_norm},
        {"seed", flags.training.seed}}},
      {"data",
       {{"map_source", flags.map_source},
        {"map_radius_m", flags.map_radius_m},
        {"left_out_uncovered_by_osm", {{"train", train_uncovered}, {"validation", val_uncovered}}},
        {"logs",
         {{"train", SortedLogs(splits[0].dirs)},
          {"validation", SortedLogs(splits[1].dirs)},
          {"test", SortedLogs(splits[2].dirs)}}}}},
  };
  // The split as loaded: each scene's name is its directory's.
  for (const auto& [key, scenes] : {std::pair{"train", &*train}, {"validation", &*val}}) {
    nlohmann::json names = nlohmann::json::array();
    for (const hivt::training::TrainingScene& scene : *scenes) names.push_back(scene.name);
    card["data"][key] = names;
  }
  if (previous_card.is_object() && previous_card.contains("best")) {
    card["best"] = previous_card["best"];
  }

  ProgressBar bar;
  while ((*trainer)->epochs_done() < flags.training.epochs) {
    const int epochs_left_after = flags.training.epochs - (*trainer)->epochs_done() - 1;
    absl::StatusOr<hivt::training::EpochReport> report = (*trainer)->RunEpoch(
        *train, *val,
        [&](const hivt::training::StepProgress& p) { bar.Update(p, epochs_left_after); });
    bar.EndEpoch();
    if (!report.ok()) {
      std::cerr << "error: " << report.status().ToString() << "\n";
      return kExitFailure;
    }
    std::string line =
        absl::StrFormat("epoch %d/%d lr %.3g train %.4f (reg %.4f cls %.4f)", report->epoch,
                        flags.training.epochs, report->learning_rate, report->train_loss,
                        report->train_regression, report->train_classification);
    if (report->validation) {
      const hivt::training::ValidationMetrics& v = *report->validation;
      absl::StrAppendFormat(&line, " | val %.4f", v.loss);
      for (const auto& [name, s] :
           {std::pair{"focal", &v.focal}, {"vehicles", &v.vehicles}, {"all", &v.all_eligible}}) {
        absl::StrAppendFormat(&line, " %s(%d) %.3f/%.3f/%.2f", name, s->count, s->min_ade_m,
                              s->min_fde_m, s->miss_rate);
      }
    }
    absl::StrAppendFormat(&line, " | %.1f s", report->seconds);
    std::cout << line << "\n" << std::flush;
    std::ofstream(csv, std::ios::app) << CsvRow(*report);
    if (absl::Status status = (*trainer)->SaveCheckpoint(last); !status.ok()) {
      std::cerr << "error: " << status.ToString() << "\n";
      return kExitFailure;
    }
    card["epochs_done"] = report->epoch;
    if (report->validation) {
      const hivt::training::ValidationMetrics& v = *report->validation;
      card["last_validation"] = {{"epoch", report->epoch},
                                 {"focal", SummaryJson(v.focal)},
                                 {"scored", SummaryJson(v.scored)},
                                 {"all_eligible", SummaryJson(v.all_eligible)},
                                 {"vehicles", SummaryJson(v.vehicles)}};
      const double value = Selected(v, flags.select_by).min_fde_m;
      if (value < best) {
        best = value;
        if (absl::Status status =
                hivt::model::SaveTensorDict((*trainer)->StateDict(), best_weights);
            !status.ok()) {
          std::cerr << "error: " << status.ToString() << "\n";
          return kExitFailure;
        }
        absl::StatusOr<std::string> digest = hivt::FileSha256Hex(best_weights);
        if (!digest.ok()) {
          std::cerr << "error: " << digest.status().ToString() << "\n";
          return kExitFailure;
        }
        identity.weights_sha256 = *std::move(digest);
        card["best"] = {{"epoch", report->epoch},
                        {"selected_by", flags.select_by + " minFDE6"},
                        {"value", value},
                        {"validation", card["last_validation"]}};
      }
    }
    absl::StatusOr<std::string> card_text = hivt::model::MergeModelCard(identity, card.dump());
    absl::Status written =
        card_text.ok() ? hivt::WriteFileAtomically(card_path, *card_text) : card_text.status();
    if (!written.ok()) {
      std::cerr << "error: " << written.ToString() << "\n";
      return kExitFailure;
    }
  }
  std::cout << "done: " << (*trainer)->epochs_done() << " epochs; checkpoint " << last.string()
            << (val->empty() ? "" : ", best weights " + best_weights.string()) << "\n";
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  flags.model.embed_dim = 64;  // HiVT-64, Argoverse 2 shape (50 / 60 steps), class input on
  flags.model.class_input = true;
  CLI::App app{"hivt-train: trains HiVT on scene directories (scenario.csv + HD map JSON)"};
  app.add_option("--train", flags.train_dirs,
                 "scene directories, or directories whose subdirectories are scenes")
      ->required();
  app.add_option("--val", flags.val_dirs,
                 "validation scene directories (validated every epoch; pick the best weights)");
  app.add_option("--test", flags.test_dirs,
                 "test scene directories: never read, only checked to share no log with --train "
                 "and --val (their logs go into the card)");
  app.add_option("--map-source", flags.map_source, "hd, osm or none")
      ->check(CLI::IsMember({"hd", "osm", "none"}));
  app.add_option("--osm", flags.osm_files, "CITY=FILE: the OSM extract of a city (map source osm)");
  app.add_option("--map-radius", flags.map_radius_m,
                 "receptive field in metres: lane segment selection and lane-actor pairs, as the "
                 "server applies it (100; up to 125 for OSM)");
  app.add_option("--out", flags.out_dir,
                 "output directory: last/, best_weights.pt, metrics.csv, card.json")
      ->required();
  app.add_flag("--resume", flags.resume, "continue from OUT/last when it exists");
  app.add_option("--init-weights", flags.init_weights,
                 "start from this official-format state_dict");
  app.add_option("--name", flags.name, "the model's name in card.json (default: --out's name)");
  app.add_option("--version", flags.version, "the model's version in card.json");
  app.add_option("--commit", flags.commit, "the commit of the tree that trains, for card.json");
  app.add_option("--select-by", flags.select_by,
                 "validation group whose minFDE6 picks the best weights")
      ->check(CLI::IsMember({"all", "focal", "scored", "vehicles"}));
  app.add_option("--embed-dim", flags.model.embed_dim, "64 (HiVT-64) or 128 (HiVT-128)");
  app.add_option("--num-heads", flags.model.num_heads);
  app.add_option("--temporal-layers", flags.model.num_temporal_layers);
  app.add_option("--global-layers", flags.model.num_global_layers);
  app.add_option("--local-radius", flags.model.local_radius, "agent-agent radius in metres");
  app.add_option("--dropout", flags.model.dropout);
  app.add_flag("!--no-class-input", flags.model.class_input, "train without the agent class input");
  app.add_option("--threads", flags.threads, "intra-op threads (0: libtorch default)");
  app.add_option("--epochs", flags.training.epochs);
  app.add_option("--batch-size", flags.training.batch_size, "scenes per step");
  app.add_option("--lr", flags.training.learning_rate);
  app.add_option("--weight-decay", flags.training.weight_decay);
  app.add_option("--cosine-epochs", flags.training.cosine_epochs, "T_max (0: --epochs)");
  const std::map<std::string, hivt::training::LocationLoss> location_losses = {
      {"nll", hivt::training::LocationLoss::kLaplaceNll},
      {"l1", hivt::training::LocationLoss::kL1}};
  app.add_option("--location-loss", flags.training.location_loss,
                 "what the locations learn from: nll (the reference's Laplace NLL) or l1 (L1 "
                 "distance; the NLL trains the scales; faster on small budgets)")
      ->transform(CLI::CheckedTransformer(location_losses, CLI::ignore_case));
  app.add_option("--clip-grad-norm", flags.training.clip_grad_norm, "0: no clipping");
  app.add_option("--seed", flags.training.seed);
  app.add_option("--max-steps-per-epoch", flags.training.max_steps_per_epoch, "0: all batches");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  // The server cuts the lane-actor pairs at its selection radius (predictor.map_radius_m), so the
  // weights learn with that one radius too.
  flags.model.map_radius = flags.map_radius_m;
  hivt::model::ConfigureRuntime(flags.threads);
  return Run(flags);
}
