// HivtOptions: the hyper-parameters of one HiVT model (official hparams.yaml names) and how it
// runs.
#pragma once

#include <cstdint>
#include <string>

#include <absl/status/status.h>

namespace hivt::model {

struct HivtOptions {
  // Architecture, named as in the official hparams.yaml; defaults are our Argoverse 2 HiVT-128.
  int64_t historical_steps = 50;  // history slots T; slot T-1 is now
  int64_t future_steps = 60;      // forecast horizon H, in steps
  int64_t num_modes = 6;          // forecast modes F per agent
  bool rotate = true;             // every input rotated into the frame of the agent it serves
  int64_t node_dim = 2;           // per-step displacement features (planar)
  int64_t edge_dim = 2;           // relative-position features (planar)
  int64_t embed_dim = 128;        // D
  int64_t num_heads = 8;          // attention heads; must divide embed_dim
  int64_t num_temporal_layers = 4;
  int64_t num_global_layers = 3;
  double local_radius = 50.0;  // metres: agent-agent edges kept per step when strictly closer
  double map_radius =
      50.0;  // metres: lane-actor pairs kept when strictly closer (docs/spec/preprocessing.md 7.5);
             // the official model uses local_radius here, so both default to 50
  // The official flag (true: all steps in one graph; false: a loop over the steps). Results are
  // identical, so the forward ignores it: whole steps per pass up to max_edges_per_pass edges.
  bool parallel = true;
  bool class_input =
      false;  // AV2 class embedding added to the centre embedding (docs/spec/preprocessing.md 5)
  int64_t num_classes = 10;  // AV2 object types: rows of local_encoder.aa_encoder.type_embed
  // Dropout probability where the reference has nn.Dropout (attention weights, after each output
  // projection and in the feed-forward blocks); active only in training mode.
  double dropout = 0.1;

  // Execution.
  std::string device = "cpu";  // "cpu", "cuda" or "cuda:<index>"
  // Edges whose messages one attention pass holds at once. Bounds the working set (about
  // 2*D floats per edge) so that large batches stay in cache and memory stays flat.
  int64_t max_edges_per_pass = 8192;
  // (Step, agent) rows one local-encoder pass holds; agents are split into passes of whole
  // histories. Bounds the node projections, feed-forward hidden rows (4*D floats each) and
  // temporal attention scores so that batch 32 stays in cache and below glibc's largest mmap
  // threshold (model/memory.h).
  int64_t max_local_rows_per_pass = 4096;

  absl::Status Validate() const;
};

}  // namespace hivt::model
