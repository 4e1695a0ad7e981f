#include "model/model_card.h"

#include <fstream>
#include <set>
#include <sstream>
#include <type_traits>
#include <utility>

#include <absl/strings/str_cat.h>
#include <nlohmann/json.hpp>

#include "common/sha256.h"
#include "common/status_macros.h"

namespace hivt::model {
namespace {

using nlohmann::json;

absl::Status CardError(absl::string_view source, absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(source, ": ", field, ": ", what));
}

// Reads `object[key]` into `out` when `object` holds it with the type of `out`.
template <typename T>
absl::Status ReadField(const json& object, absl::string_view source, const std::string& path,
                       const char* key, T* out, bool required) {
  const auto it = object.find(key);
  if (it == object.end()) {
    return required ? CardError(source, absl::StrCat(path, key), "missing") : absl::OkStatus();
  }
  bool typed = false;
  if constexpr (std::is_same_v<T, bool>) {
    typed = it->is_boolean();
  } else if constexpr (std::is_integral_v<T>) {
    typed = it->is_number_integer();
  } else if constexpr (std::is_floating_point_v<T>) {
    typed = it->is_number();
  } else {
    typed = it->is_string();
  }
  if (!typed) return CardError(source, absl::StrCat(path, key), "wrong type");
  *out = it->get<T>();
  return absl::OkStatus();
}

// The hyper-parameters, as official hparams.yaml names them. Every architecture field is
// required, so that a card never silently takes a default the weights were not trained with.
absl::Status ReadHparams(const json& model, absl::string_view source, HivtOptions* options) {
  if (!model.is_object()) return CardError(source, "model", "expected an object");
  static const std::set<std::string> kKnown = {
      "historical_steps",  "future_steps", "num_modes",  "rotate",   "node_dim",
      "edge_dim",          "embed_dim",    "num_heads",  "dropout",  "num_temporal_layers",
      "num_global_layers", "local_radius", "map_radius", "parallel", "class_input",
      "num_classes"};
  for (const auto& [key, value] : model.items()) {
    if (kKnown.count(key) == 0) {
      return CardError(source, absl::StrCat("model.", key), "unknown hyper-parameter");
    }
  }
  const std::string path = "model.";
  HivtOptions& m = *options;
  HIVT_RETURN_IF_ERROR(
      ReadField(model, source, path, "historical_steps", &m.historical_steps, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "future_steps", &m.future_steps, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "num_modes", &m.num_modes, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "rotate", &m.rotate, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "node_dim", &m.node_dim, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "edge_dim", &m.edge_dim, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "embed_dim", &m.embed_dim, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "num_heads", &m.num_heads, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "dropout", &m.dropout, false));
  HIVT_RETURN_IF_ERROR(
      ReadField(model, source, path, "num_temporal_layers", &m.num_temporal_layers, true));
  HIVT_RETURN_IF_ERROR(
      ReadField(model, source, path, "num_global_layers", &m.num_global_layers, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "local_radius", &m.local_radius, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "map_radius", &m.map_radius, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "parallel", &m.parallel, false));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "class_input", &m.class_input, true));
  HIVT_RETURN_IF_ERROR(ReadField(model, source, path, "num_classes", &m.num_classes, true));
  if (absl::Status status = m.Validate(); !status.ok()) {
    return CardError(source, "model", status.message());
  }
  return absl::OkStatus();
}

json HparamsJson(const HivtOptions& m) {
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

bool IsMapSourceName(const std::string& name) {
  return name == "hd" || name == "osm" || name == "none";
}

}  // namespace

absl::StatusOr<ModelCard> ParseModelCard(absl::string_view text, absl::string_view source) {
  const json card = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (card.is_discarded() || !card.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": not a JSON object"));
  }
  int schema = 0;
  HIVT_RETURN_IF_ERROR(ReadField(card, source, "", "schema", &schema, true));
  if (schema != kModelCardSchema) {
    return CardError(
        source, "schema",
        absl::StrCat("version ", schema, " is not ", kModelCardSchema, " (docs/model-card.md)"));
  }
  ModelCard out;
  HIVT_RETURN_IF_ERROR(ReadField(card, source, "", "name", &out.name, true));
  // Bounded: every forecast carries them (the answer-size estimate allows for 64 bytes each).
  if (out.name.empty() || out.name.size() > kMaxModelNameBytes) {
    return CardError(source, "name", absl::StrCat("must be 1 to ", kMaxModelNameBytes, " bytes"));
  }
  HIVT_RETURN_IF_ERROR(ReadField(card, source, "", "version", &out.version, true));
  if (out.version.size() > kMaxModelNameBytes) {
    return CardError(source, "version",
                     absl::StrCat("must be at most ", kMaxModelNameBytes, " bytes"));
  }
  HIVT_RETURN_IF_ERROR(ReadField(card, source, "", "trained", &out.trained, true));
  HIVT_RETURN_IF_ERROR(ReadField(card, source, "", "architecture", &out.architecture, true));
  if (out.architecture != "hivt") {
    return CardError(source, "architecture",
                     absl::StrCat("'", out.architecture, "' is not served (only hivt)"));
  }
  HIVT_RETURN_IF_ERROR(ReadField(card, source, "", "map_source", &out.map_source, true));
  if (!IsMapSourceName(out.map_source)) {
    return CardError(source, "map_source",
                     absl::StrCat("'", out.map_source, "': expected hd, osm or none"));
  }
  const auto model = card.find("model");
  if (model == card.end()) return CardError(source, "model", "missing");
  HIVT_RETURN_IF_ERROR(ReadHparams(*model, source, &out.model));
  if (const auto weights = card.find("weights"); weights != card.end()) {
    if (!weights->is_object()) return CardError(source, "weights", "expected an object");
    HIVT_RETURN_IF_ERROR(
        ReadField(*weights, source, "weights.", "sha256", &out.weights_sha256, false));
  }
  HIVT_RETURN_IF_ERROR(ReadField(card, source, "", "commit", &out.commit, false));
  if (const auto data = card.find("data"); data != card.end() && data->is_object()) {
    HIVT_RETURN_IF_ERROR(ReadField(*data, source, "data.", "train_split", &out.train_split, false));
    HIVT_RETURN_IF_ERROR(
        ReadField(*data, source, "data.", "validation_split", &out.validation_split, false));
  }
  return out;
}

absl::StatusOr<std::string> MergeModelCard(const ModelCard& card, absl::string_view existing) {
  json merged = json::object();
  if (!existing.empty()) {
    merged = json::parse(existing, nullptr, /*allow_exceptions=*/false);
    if (merged.is_discarded() || !merged.is_object()) {
      return absl::InvalidArgumentError("the existing card is not a JSON object");
    }
  }
  merged["schema"] = kModelCardSchema;
  merged["name"] = card.name;
  merged["version"] = card.version;
  merged["trained"] = card.trained;
  merged["architecture"] = card.architecture;
  merged["map_source"] = card.map_source;
  merged["model"] = HparamsJson(card.model);
  merged["weights"] = {{"file", kModelWeightsFile}, {"sha256", card.weights_sha256}};
  merged["commit"] = card.commit;
  if (!merged.contains("data") || !merged["data"].is_object()) merged["data"] = json::object();
  merged["data"]["train_split"] = card.train_split;
  merged["data"]["validation_split"] = card.validation_split;
  return merged.dump(2) + "\n";
}

absl::StatusOr<ModelDirectory> OpenModelDirectory(const std::filesystem::path& dir) {
  ModelDirectory opened;
  opened.dir = dir;
  const std::filesystem::path card_path = dir / kModelCardFile;
  std::ifstream in(card_path);
  if (!in) {
    return absl::NotFoundError(absl::StrCat(card_path.string(),
                                            ": cannot read the model card (a model directory "
                                            "holds card.json and weights.pt)"));
  }
  std::stringstream text;
  text << in.rdbuf();
  HIVT_ASSIGN_OR_RETURN(opened.card, ParseModelCard(text.str(), card_path.string()));
  opened.weights = dir / kModelWeightsFile;
  HIVT_ASSIGN_OR_RETURN(opened.weights_sha256, FileSha256Hex(opened.weights));
  if (!opened.card.weights_sha256.empty() && opened.card.weights_sha256 != opened.weights_sha256) {
    return absl::FailedPreconditionError(absl::StrCat(
        opened.weights.string(), ": SHA-256 ", opened.weights_sha256, " differs from the card's ",
        opened.card.weights_sha256, " (the weights were replaced without their card)"));
  }
  return opened;
}

}  // namespace hivt::model
