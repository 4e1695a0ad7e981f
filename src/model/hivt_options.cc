#include "model/hivt_options.h"

#include <absl/strings/match.h>
#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/string_view.h>
#include <absl/strings/strip.h>

namespace hivt::model {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("model.", field, ": ", what));
}

bool IsDeviceName(absl::string_view device) {
  if (device == "cpu" || device == "cuda") return true;
  int index = 0;
  return absl::ConsumePrefix(&device, "cuda:") && absl::SimpleAtoi(device, &index) && index >= 0;
}

}  // namespace

absl::Status HivtOptions::Validate() const {
  if (historical_steps < 2) return Invalid("historical_steps", "must be at least 2");
  if (future_steps < 1) return Invalid("future_steps", "must be positive");
  if (num_modes < 1) return Invalid("num_modes", "must be positive");
  // The inputs are planar displacements and offsets; the agent-frame rotation needs exactly 2.
  if (node_dim != 2) return Invalid("node_dim", "must be 2 (planar inputs)");
  if (edge_dim != 2) return Invalid("edge_dim", "must be 2 (planar inputs)");
  if (embed_dim < 1) return Invalid("embed_dim", "must be positive");
  if (num_heads < 1 || embed_dim % num_heads != 0) {
    return Invalid("num_heads", absl::StrCat("must divide embed_dim ", embed_dim));
  }
  if (num_temporal_layers < 1) return Invalid("num_temporal_layers", "must be positive");
  if (num_global_layers < 1) return Invalid("num_global_layers", "must be positive");
  if (!(local_radius > 0)) return Invalid("local_radius", "must be a positive number of metres");
  if (!(map_radius > 0)) return Invalid("map_radius", "must be a positive number of metres");
  if (num_classes < 1) return Invalid("num_classes", "must be positive");
  if (!(dropout >= 0.0 && dropout < 1.0)) return Invalid("dropout", "must be in [0, 1)");
  if (!IsDeviceName(device)) {
    return Invalid("device", absl::StrCat("'", device, "' is not cpu, cuda or cuda:<index>"));
  }
  if (max_edges_per_pass < 1) return Invalid("max_edges_per_pass", "must be positive");
  if (max_local_rows_per_pass < 1) {
    return Invalid("max_local_rows_per_pass", "must be positive");
  }
  return absl::OkStatus();
}

}  // namespace hivt::model
