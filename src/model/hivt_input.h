// HivtInput: the tensors of one HiVT forward, with the official input names. Several scenes are
// concatenated into one graph as PyTorch Geometric batches them (indices offset, no padding).
#pragma once

#include <cstdint>

#include <ATen/core/Tensor.h>

namespace hivt::model {

struct HivtInput {
  at::Tensor x;                   // [N, T, 2] float32: per-step displacement, scene frame
  at::Tensor positions;           // [N, T or T+H, 2] float32: scene-frame positions (read at < T)
  at::Tensor edge_index;          // [2, E] int64: all ordered agent pairs (source j, target i)
  at::Tensor padding_mask;        // [N, T+H] bool: true = step unobserved / no target
  at::Tensor bos_mask;            // [N, T] bool: a track (re)starts at step t
  at::Tensor rotate_angles;       // [N] float32: agent heading relative to the scene frame
  at::Tensor lane_vectors;        // [L, 2] float32
  at::Tensor is_intersections;    // [L] uint8
  at::Tensor turn_directions;     // [L] uint8
  at::Tensor traffic_controls;    // [L] uint8
  at::Tensor lane_actor_index;    // [2, E_al] int64: row 0 lane segment, row 1 agent
  at::Tensor lane_actor_vectors;  // [E_al, 2] float32: lane start minus agent position now
  at::Tensor agent_type;          // [N] int64: class input (read only when class input is on)
  at::Tensor ptr;                 // [B+1] int64: node offsets of the scenes
  at::Tensor y;                   // [N, H, 2] float32: ground-truth future (training only)
};

}  // namespace hivt::model
