// ModelCard: what a model directory (card.json + weights.pt) says about its model, so that the
// directory alone describes it: identity, architecture, the map source it was trained for, the
// data it saw and the digest of its weights. One schema (docs/model-card.md): hivt-train writes it,
// HivtModel::Create(model_dir) reads and checks it. The card's other sections (training
// settings, validation history) are kept as they are but not interpreted here.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>

#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

#include "model/hivt_options.h"

namespace hivt::model {

inline constexpr int kModelCardSchema = 1;
inline constexpr char kModelCardFile[] = "card.json";
inline constexpr char kModelWeightsFile[] = "weights.pt";
inline constexpr size_t kMaxModelNameBytes = 64;  // name and version each

struct ModelCard {
  std::string name;      // reported by GetModelInfo and in every forecast, e.g. "hivt64-hd"
  std::string version;   // of this model's weights, e.g. "2026-12-18"
  bool trained = false;  // false: fixture or random weights, forecasts are noise
  std::string architecture = "hivt";
  HivtOptions model;  // hyper-parameters (official hparams.yaml names); execution fields unused
  std::string map_source;      // "hd", "osm" or "none": the lane features the weights learned
  std::string weights_sha256;  // hex digest of weights.pt; empty: not recorded (not checked)
  std::string commit;          // the tree that trained it; empty: unknown
  std::string train_split;     // file naming the training logs (models/split-train.txt)
  std::string validation_split;
};

// Parses card.json text; INVALID_ARGUMENT naming `source` and the field for a missing or mistyped
// field or an unknown schema. Fields this struct does not hold are ignored.
absl::StatusOr<ModelCard> ParseModelCard(absl::string_view json, absl::string_view source);

// The card's fields as a JSON object text merged into `existing` (another card.json's text, or
// empty): fields of ModelCard replaced, every other section of `existing` kept.
absl::StatusOr<std::string> MergeModelCard(const ModelCard& card, absl::string_view existing);

// A model directory opened: its card, read and checked (schema, architecture "hivt", options
// valid), and its weights file, whose SHA-256 matches the card's when the card records one.
struct ModelDirectory {
  std::filesystem::path dir;
  ModelCard card;
  std::filesystem::path weights;
  std::string weights_sha256;  // as computed from the file
};
absl::StatusOr<ModelDirectory> OpenModelDirectory(const std::filesystem::path& dir);

}  // namespace hivt::model
