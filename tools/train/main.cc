// hivt-train: trains HiVT on scene directories (scenario.csv + log_map_archive_*.json, the
// format hivt-client and hivt-inspect read) with map source HD, OSM or none; checkpoints every
// epoch, resumes, validates on held-out scenes and keeps the best weights with a model card.
// The splits go by log, never by window: a log whose scenes appear in two of --train, --val and
// --test is refused. Exit 0 when every epoch ran, 1 on failure, 2 on usage errors (a log in two
// splits included).
#include <algorithm>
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
#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_split.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "common/atomic_file.h"
#include "inspect/scene_source.h"
#include "model/tensor_dict.h"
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
  hivt::model::HivtOptions model;
  hivt::training::TrainerOptions training;
};

// Scene directories: a directory with a scenario.csv, or every such directory directly below it.
std::vector<std::filesystem::path> SceneDirs(const std::vector<std::filesystem::path>& roots) {
  std::vector<std::filesystem::path> dirs;
  for (const std::filesystem::path& root : roots) {
    if (std::filesystem::exists(root / "scenario.csv")) {
      dirs.push_back(root);
      continue;
    }
    std::vector<std::filesystem::path> below;
    std::error_code error;
    for (const auto& entry : std::filesystem::directory_iterator(root, error)) {
      if (std::filesystem::exists(entry.path() / "scenario.csv")) below.push_back(entry.path());
    }
    std::sort(below.begin(), below.end());
    dirs.insert(dirs.end(), below.begin(), below.end());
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
    for (const auto& entry : std::filesystem::directory_iterator(dir, error)) {
      const std::string name = entry.path().filename().string();
      if (!absl::StartsWith(name, "log_map_archive_") || !absl::EndsWith(name, ".json") ||
          !entry.is_symlink(error)) {
        continue;
      }
      const std::filesystem::path target = std::filesystem::canonical(entry.path(), error);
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

absl::StatusOr<std::vector<hivt::training::TrainingScene>> LoadScenes(
    const std::vector<std::filesystem::path>& roots, const Flags& flags,
    const std::map<std::string, std::filesystem::path>& osm_by_city, int* uncovered) {
  std::vector<hivt::training::TrainingScene> scenes;
  std::map<std::string, std::shared_ptr<const hivt::inspect::OsmCityMap>> osm_maps;  // by city
  for (const std::filesystem::path& dir : SceneDirs(roots)) {
    hivt::inspect::SceneSourceOptions options;
    options.scene_dir = dir;
    options.map_source = *hivt::inspect::ParseMapSource(flags.map_source);
    options.map_radius_m = flags.map_radius_m;
    if (options.map_source == hivt::scene::MapSource::kOsm) {
      absl::StatusOr<hivt::scene::ScenarioFile> scenario =
          hivt::scene::ReadScenarioCsv(dir / "scenario.csv");
      if (!scenario.ok()) return scenario.status();
      const std::string city(hivt::scene::CityCode(scenario->scene.city));
      const auto osm = osm_by_city.find(city);
      if (osm == osm_by_city.end()) {
        return absl::InvalidArgumentError(
            absl::StrCat(dir.string(), ": city ", city, " has no --osm ", city, "=FILE"));
      }
      options.osm_file = osm->second;
      std::shared_ptr<const hivt::inspect::OsmCityMap>& osm_map = osm_maps[city];
      if (!osm_map) {
        absl::StatusOr<std::shared_ptr<const hivt::inspect::OsmCityMap>> read =
            hivt::inspect::LoadOsmCityMap(osm->second, scenario->scene.city);
        if (!read.ok()) return read.status();
        osm_map = *std::move(read);
      }
      options.osm_map = osm_map;
    }
    absl::StatusOr<std::unique_ptr<hivt::inspect::LoadedScene>> loaded =
        hivt::inspect::LoadScene(options);
    if (options.map_source == hivt::scene::MapSource::kOsm &&
        loaded.status().code() == absl::StatusCode::kFailedPrecondition) {
      ++*uncovered;  // outside the city's OSM region: nothing to learn about OSM maps there
      continue;
    }
    if (!loaded.ok()) return loaded.status();
    scenes.push_back(hivt::training::MakeTrainingScene(dir.filename().string(), (*loaded)->encoded,
                                                       (*loaded)->scenario));
  }
  if (scenes.empty() && !roots.empty()) {
    return absl::NotFoundError("no scene directory (with a scenario.csv) under the given paths");
  }
  return scenes;
}

std::string Duration(double seconds) {
  const int total = static_cast<int>(seconds + 0.5);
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

nlohmann::json ModelJson(const hivt::model::HivtOptions& m) {
  return {{"historical_steps", m.historical_steps},
          {"future_steps", m.future_steps},
          {"num_modes", m.num_modes},
          {"rotate", m.rotate},
          {"node_dim", m.node_dim},
          {"edge_dim", m.edge_dim},
          {"embed_dim", m.embed_dim},
          {"num_heads", m.num_heads},
          {"dropout", m.dropout},
          {"num_temporal_layers", m.num_temporal_layers},
          {"num_global_layers", m.num_global_layers},
          {"local_radius", m.local_radius},
          {"map_radius", m.map_radius},
          {"parallel", m.parallel},
          {"class_input", m.class_input},
          {"num_classes", m.num_classes}};
}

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
  const std::vector<SplitScenes> splits = {{"--train", SceneDirs(flags.train_dirs)},
                                           {"--val", SceneDirs(flags.val_dirs)},
                                           {"--test", SceneDirs(flags.test_dirs)}};
  if (const std::optional<std::string> shared = LogInTwoSplits(splits)) {
    std::cerr << "error: " << *shared << "\n";
    return kExitUsage;
  }
  int train_uncovered = 0, val_uncovered = 0;
  absl::StatusOr<std::vector<hivt::training::TrainingScene>> train =
      LoadScenes(flags.train_dirs, flags, osm_by_city, &train_uncovered);
  absl::StatusOr<std::vector<hivt::training::TrainingScene>> val =
      train.ok() ? LoadScenes(flags.val_dirs, flags, osm_by_city, &val_uncovered) : train;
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

  nlohmann::json card = {
      {"model", ModelJson(flags.model)},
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
        if (absl::Status status = hivt::model::SaveTensorDict((*trainer)->StateDict(),
                                                              flags.out_dir / "best_weights.pt");
            !status.ok()) {
          std::cerr << "error: " << status.ToString() << "\n";
          return kExitFailure;
        }
        card["best"] = {{"epoch", report->epoch},
                        {"selected_by", flags.select_by + " minFDE6"},
                        {"value", value},
                        {"validation", card["last_validation"]}};
      }
    }
    if (absl::Status status = hivt::WriteFileAtomically(card_path, card.dump(2) + "\n");
        !status.ok()) {
      std::cerr << "error: " << status.ToString() << "\n";
      return kExitFailure;
    }
  }
  std::cout << "done: " << (*trainer)->epochs_done() << " epochs; checkpoint " << last.string()
            << (val->empty() ? ""
                             : ", best weights " + (flags.out_dir / "best_weights.pt").string())
            << "\n";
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
  app.add_option("--threads", flags.model.intra_op_threads,
                 "intra-op threads (0: libtorch default)");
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
  return Run(flags);
}
