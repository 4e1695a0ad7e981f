#include "model/local_encoder.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/dropout.h>

#include "model/batched_matmul.h"
#include "model/graph_ops.h"
#include "model/row_ops.h"
#include "model/sequential_layers.h"

namespace hivt::model {
namespace {

using torch::nn::LayerNorm;
using torch::nn::LayerNormOptions;
using torch::nn::Linear;

LayerNorm Norm(int64_t dim) { return LayerNorm(LayerNormOptions({dim})); }

// The module's values through DirectLinear (model/batched_matmul.h).
at::Tensor ApplyLinear(const Linear& linear, const at::Tensor& x) {
  return DirectLinear(x, linear->weight, linear->bias);
}

}  // namespace

torch::nn::Sequential FeedForward(int64_t embed_dim, double dropout) {
  return torch::nn::Sequential(Linear(embed_dim, embed_dim * 4), torch::nn::ReLU(),
                               torch::nn::Dropout(dropout), Linear(embed_dim * 4, embed_dim),
                               torch::nn::Dropout(dropout));
}

AAEncoderImpl::AAEncoderImpl(const HivtOptions& options)
    : options_(options),
      center_embed_(register_module("center_embed",
                                    SingleInputEmbedding(options.node_dim, options.embed_dim))),
      nbr_embed_(register_module(
          "nbr_embed",
          MultipleInputEmbedding(std::vector<int64_t>{options.node_dim, options.edge_dim},
                                 options.embed_dim))),
      lin_q_(register_module("lin_q", Linear(options.embed_dim, options.embed_dim))),
      lin_k_(register_module("lin_k", Linear(options.embed_dim, options.embed_dim))),
      lin_v_(register_module("lin_v", Linear(options.embed_dim, options.embed_dim))),
      lin_self_(register_module("lin_self", Linear(options.embed_dim, options.embed_dim))),
      lin_ih_(register_module("lin_ih", Linear(options.embed_dim, options.embed_dim))),
      lin_hh_(register_module("lin_hh", Linear(options.embed_dim, options.embed_dim))),
      out_proj_(register_module("out_proj", Linear(options.embed_dim, options.embed_dim))),
      norm1_(register_module("norm1", Norm(options.embed_dim))),
      norm2_(register_module("norm2", Norm(options.embed_dim))),
      mlp_(register_module("mlp", FeedForward(options.embed_dim, options.dropout))),
      bos_token_(register_parameter("bos_token",
                                    at::empty({options.historical_steps, options.embed_dim}))) {
  if (options.class_input) {
    type_embed_ =
        register_module("type_embed", torch::nn::Embedding(options.num_classes, options.embed_dim));
  }
}

void AAEncoderImpl::Pack() {
  nbr_embed_->Pack();
  node_weight_ = at::cat({lin_q_->weight, lin_hh_->weight, lin_self_->weight});
  node_bias_ = at::cat({lin_q_->bias, lin_hh_->bias, lin_self_->bias});
  edge_weight_ = at::cat({lin_k_->weight, lin_v_->weight});
  edge_bias_ = at::cat({lin_k_->bias, lin_v_->bias});
}

at::Tensor AAEncoderImpl::forward(const at::Tensor& x, const StepGraph& graph,
                                  const AgentRange& targets, const at::Tensor& bos_mask,
                                  const at::Tensor& rotate_mat, const at::Tensor& agent_type) {
  const int64_t num_agents = targets.size();
  const int64_t steps = options_.historical_steps;
  const int64_t dim = options_.embed_dim;
  const at::Tensor x_steps = x.transpose(0, 1).contiguous();  // [T, N, 2], every agent
  const at::Tensor frames_of_targets =
      rotate_mat.defined() ? rotate_mat.narrow(0, targets.first, num_agents) : at::Tensor();
  at::Tensor center_in = x_steps.narrow(1, targets.first, num_agents);
  if (frames_of_targets.defined()) center_in = RotateVectors(center_in, frames_of_targets);
  at::Tensor center = at::where(bos_mask.narrow(0, targets.first, num_agents).t().unsqueeze(-1),
                                bos_token_.unsqueeze(1), center_embed_(center_in.contiguous()));
  // Class input (docs/spec/preprocessing.md 5): after the BOS substitution, so every step carries
  // the class.
  if (options_.class_input) {
    center = center + type_embed_(agent_type.narrow(0, targets.first, num_agents));
  }
  center = center.reshape({steps * num_agents, dim});

  const at::Tensor node =
      DirectLinear(ApplyNorm(*norm1_, center), node_weight_, node_bias_);  // q | hh | self
  const at::Tensor query = node.narrow(1, 0, dim);
  at::Tensor aggregate = at::zeros({steps * num_agents, dim}, center.options());
  const at::Tensor x_nodes = x_steps.view({-1, 2});
  // Whole steps per pass up to the edge budget whatever `parallel` says: the results do not
  // depend on it, and one step per pass ran ~40 operations per step on a few dozen edges each.
  for (const EdgePass& pass : PlanEdgePasses(graph.step_ends, options_.max_edges_per_pass)) {
    const int64_t num_edges = pass.end_edge - pass.first_edge;
    if (num_edges == 0) continue;
    const at::Tensor source = graph.source.narrow(0, pass.first_edge, num_edges);
    const at::Tensor target = graph.target.narrow(0, pass.first_edge, num_edges);
    // The neighbour's displacement and the offset, both in the target agent's frame.
    const at::Tensor vectors = at::stack(
        {x_nodes.index_select(0, source), graph.edge_attr.narrow(0, pass.first_edge, num_edges)},
        1);
    const at::Tensor frames = frames_of_targets.defined()
                                  ? frames_of_targets.index_select(
                                        0, graph.target_agent.narrow(0, pass.first_edge, num_edges))
                                  : at::Tensor();
    const at::Tensor key_value =
        DirectLinear(nbr_embed_(RotateRows(vectors, frames)), edge_weight_, edge_bias_);
    const int64_t first_node = pass.first_group * num_agents;
    at::Tensor pass_aggregate =
        aggregate.narrow(0, first_node, (pass.end_group - pass.first_group) * num_agents);
    AttendOverEdges(query, target, key_value.narrow(1, 0, dim), key_value.narrow(1, dim, dim),
                    target - first_node, options_.num_heads, is_training() ? options_.dropout : 0.0,
                    pass_aggregate);
  }
  const at::Tensor update = GatedUpdate(aggregate, lin_ih_->weight, lin_ih_->bias,
                                        node.narrow(1, dim, dim), node.narrow(1, 2 * dim, dim));
  center = center + DropoutIf(ApplyLinear(out_proj_, update), options_.dropout, is_training());
  center = center + ApplyFeedForward(mlp_, ApplyNorm(*norm2_, center));
  return center.view({steps, num_agents, dim});
}

SelfAttentionImpl::SelfAttentionImpl(int64_t embed_dim, int64_t num_heads, double dropout)
    : embed_dim_(embed_dim),
      num_heads_(num_heads),
      dropout_(dropout),
      in_proj_weight_(register_parameter("in_proj_weight", at::empty({3 * embed_dim, embed_dim}))),
      in_proj_bias_(register_parameter("in_proj_bias", at::empty({3 * embed_dim}))),
      out_proj_(register_module("out_proj", Linear(embed_dim, embed_dim))) {}

void SelfAttentionImpl::Pack() {
  const int64_t head_dim = embed_dim_ / num_heads_;
  key_value_weight_ = in_proj_weight_.narrow(0, embed_dim_, 2 * embed_dim_)
                          .view({2, num_heads_, head_dim, embed_dim_})
                          .transpose(0, 1)
                          .reshape({2 * embed_dim_, embed_dim_});
  key_value_bias_ = in_proj_bias_.narrow(0, embed_dim_, 2 * embed_dim_)
                        .view({2, num_heads_, head_dim})
                        .transpose(0, 1)
                        .reshape({2 * embed_dim_});
}

at::Tensor SelfAttentionImpl::forward(const at::Tensor& x, const at::Tensor& mask,
                                      bool last_row_only) {
  const int64_t length = x.size(0);
  const int64_t batch = x.size(1);
  const int64_t pairs = batch * num_heads_;
  const int64_t head_dim = embed_dim_ / num_heads_;
  // [L, N*heads, (key, value), head_dim]: each (agent, head) matrix is a strided view.
  const at::Tensor key_value =
      DirectLinear(x, key_value_weight_, key_value_bias_).view({length, pairs, 2, head_dim});
  const at::Tensor keys = key_value.select(2, 0).transpose(0, 1);    // [N*heads, L, head_dim]
  const at::Tensor values = key_value.select(2, 1).transpose(0, 1);  // [N*heads, L, head_dim]
  const at::Tensor rows = last_row_only ? x.narrow(0, length - 1, 1) : x;
  const int64_t num_rows = rows.size(0);
  const at::Tensor query = DirectLinear(rows, in_proj_weight_.narrow(0, 0, embed_dim_),
                                        in_proj_bias_.narrow(0, 0, embed_dim_))
                               .view({num_rows, pairs, head_dim})
                               .transpose(0, 1)
                               .div(std::sqrt(static_cast<double>(head_dim)));
  at::Tensor scores =
      BatchedMatmul(query, keys.transpose(1, 2), mask.narrow(0, length - num_rows, num_rows));
  SoftmaxRowsInPlace(scores);
  const at::Tensor weights = DropoutIf(scores, dropout_, is_training());
  // Each (agent, head) output lands in its columns of [rows, N, D], the layout out_proj reads.
  const at::Tensor out = at::empty({num_rows, batch, embed_dim_}, x.options());
  BatchedMatmulInto(weights, values, out.view({num_rows, pairs, head_dim}).transpose(0, 1));
  return ApplyLinear(out_proj_, out);
}

TemporalEncoderLayerImpl::TemporalEncoderLayerImpl(int64_t embed_dim, int64_t num_heads,
                                                   double dropout)
    : dropout_(dropout),
      self_attn_(register_module("self_attn", SelfAttention(embed_dim, num_heads, dropout))),
      linear1_(register_module("linear1", Linear(embed_dim, embed_dim * 4))),
      linear2_(register_module("linear2", Linear(embed_dim * 4, embed_dim))),
      norm1_(register_module("norm1", Norm(embed_dim))),
      norm2_(register_module("norm2", Norm(embed_dim))) {}

at::Tensor TemporalEncoderLayerImpl::forward(const at::Tensor& x, const at::Tensor& mask,
                                             bool last_row_only) {
  const at::Tensor residual = last_row_only ? x.narrow(0, x.size(0) - 1, 1) : x;
  const bool training = is_training();
  const at::Tensor out =
      residual +
      DropoutIf(self_attn_(ApplyNorm(*norm1_, x), mask, last_row_only), dropout_, training);
  const at::Tensor hidden =
      DropoutIf(ApplyLinear(linear1_, ApplyNorm(*norm2_, out)).relu_(), dropout_, training);
  return out + DropoutIf(ApplyLinear(linear2_, hidden), dropout_, training);
}

TemporalEncoderImpl::TemporalEncoderImpl(const HivtOptions& options)
    : norm_(Norm(options.embed_dim)) {
  // nn.TransformerEncoder's layout: "transformer_encoder.layers.<l>", "transformer_encoder.norm".
  auto transformer_encoder =
      register_module("transformer_encoder", std::make_shared<torch::nn::Module>());
  layers_ = transformer_encoder->register_module("layers", torch::nn::ModuleList());
  for (int64_t l = 0; l < options.num_temporal_layers; ++l) {
    layer_list_.push_back(
        TemporalEncoderLayer(options.embed_dim, options.num_heads, options.dropout));
    layers_->push_back(layer_list_.back());
  }
  transformer_encoder->register_module("norm", norm_);
  padding_token_ = register_parameter("padding_token",
                                      at::empty({options.historical_steps, 1, options.embed_dim}));
  cls_token_ = register_parameter("cls_token", at::empty({1, 1, options.embed_dim}));
  pos_embed_ = register_parameter("pos_embed",
                                  at::empty({options.historical_steps + 1, 1, options.embed_dim}));
  const int64_t length = options.historical_steps + 1;
  attn_mask_ = register_buffer("attn_mask", at::full({length, length}, -INFINITY).triu(1));
}

void TemporalEncoderImpl::Pack() {
  for (TemporalEncoderLayer& layer : layer_list_) layer->Pack();
}

at::Tensor TemporalEncoderImpl::forward(const at::Tensor& x, const at::Tensor& padding_mask,
                                        TensorDict* intermediates) {
  const int64_t batch = x.size(1);
  at::Tensor h = at::where(padding_mask.t().unsqueeze(-1), padding_token_, x);
  h = at::cat({h, cls_token_.expand({1, batch, x.size(2)})}, 0) + pos_embed_;
  if (intermediates != nullptr) intermediates->emplace_back("temporal_in", h);
  std::vector<at::Tensor> layer_outputs;
  for (size_t l = 0; l < layer_list_.size(); ++l) {
    // Only the summary row of the last layer is read, unless every layer output is recorded.
    const bool last_row_only = l + 1 == layer_list_.size() && intermediates == nullptr;
    h = layer_list_[l](h, attn_mask_, last_row_only);
    if (intermediates != nullptr) layer_outputs.push_back(h);
  }
  at::Tensor out = ApplyNorm(*norm_, h.select(0, h.size(0) - 1));
  if (intermediates != nullptr) {
    intermediates->emplace_back("temporal_layers", at::stack(layer_outputs));
    intermediates->emplace_back("temporal_embed", out);
  }
  return out;
}

ALEncoderImpl::ALEncoderImpl(const HivtOptions& options)
    : options_(options),
      lane_embed_(register_module(
          "lane_embed",
          MultipleInputEmbedding(std::vector<int64_t>{options.node_dim, options.edge_dim},
                                 options.embed_dim))),
      lin_q_(register_module("lin_q", Linear(options.embed_dim, options.embed_dim))),
      lin_k_(register_module("lin_k", Linear(options.embed_dim, options.embed_dim))),
      lin_v_(register_module("lin_v", Linear(options.embed_dim, options.embed_dim))),
      lin_self_(register_module("lin_self", Linear(options.embed_dim, options.embed_dim))),
      lin_ih_(register_module("lin_ih", Linear(options.embed_dim, options.embed_dim))),
      lin_hh_(register_module("lin_hh", Linear(options.embed_dim, options.embed_dim))),
      out_proj_(register_module("out_proj", Linear(options.embed_dim, options.embed_dim))),
      norm1_(register_module("norm1", Norm(options.embed_dim))),
      norm2_(register_module("norm2", Norm(options.embed_dim))),
      mlp_(register_module("mlp", FeedForward(options.embed_dim, options.dropout))),
      is_intersection_embed_(
          register_parameter("is_intersection_embed", at::empty({2, options.embed_dim}))),
      turn_direction_embed_(
          register_parameter("turn_direction_embed", at::empty({3, options.embed_dim}))),
      traffic_control_embed_(
          register_parameter("traffic_control_embed", at::empty({2, options.embed_dim}))) {}

void ALEncoderImpl::Pack() {
  lane_embed_->Pack();
  node_weight_ = at::cat({lin_q_->weight, lin_hh_->weight, lin_self_->weight});
  node_bias_ = at::cat({lin_q_->bias, lin_hh_->bias, lin_self_->bias});
  edge_weight_ = at::cat({lin_k_->weight, lin_v_->weight});
  edge_bias_ = at::cat({lin_k_->bias, lin_v_->bias});
  // Row is_intersection * 6 + turn_direction * 2 + traffic_control.
  category_table_ =
      (is_intersection_embed_.view({2, 1, 1, -1}) + turn_direction_embed_.view({1, 3, 1, -1}) +
       traffic_control_embed_.view({1, 1, 2, -1}))
          .reshape({12, -1});
}

at::Tensor ALEncoderImpl::forward(const at::Tensor& x_actor, const HivtInput& input,
                                  const at::Tensor& edge_index, const at::Tensor& edge_attr,
                                  const at::Tensor& rotate_mat) {
  const int64_t num_agents = x_actor.size(0);
  const int64_t dim = options_.embed_dim;
  const at::Tensor node =
      DirectLinear(ApplyNorm(*norm1_, x_actor), node_weight_, node_bias_);  // q | hh | self
  const at::Tensor query = node.narrow(1, 0, dim);
  at::Tensor aggregate = at::zeros({num_agents, dim}, x_actor.options());
  const at::Tensor category = input.is_intersections.to(at::kLong) * 6 +
                              input.turn_directions.to(at::kLong) * 2 +
                              input.traffic_controls.to(at::kLong);
  at::Tensor lanes = edge_index.select(0, 0);
  at::Tensor actors = edge_index.select(0, 1);
  at::Tensor offsets = edge_attr;
  const TargetPlan plan = PlanByTarget(actors, num_agents, options_.max_edges_per_pass);
  if (plan.order.defined()) {
    lanes = lanes.index_select(0, plan.order);
    actors = actors.index_select(0, plan.order);
    offsets = offsets.index_select(0, plan.order);
  }
  for (const EdgePass& pass : plan.passes) {
    const int64_t num_edges = pass.end_edge - pass.first_edge;
    if (num_edges == 0) continue;
    const at::Tensor lane = lanes.narrow(0, pass.first_edge, num_edges);
    const at::Tensor actor = actors.narrow(0, pass.first_edge, num_edges);
    const at::Tensor vectors = at::stack(
        {input.lane_vectors.index_select(0, lane), offsets.narrow(0, pass.first_edge, num_edges)},
        1);
    const at::Tensor frames =
        rotate_mat.defined() ? rotate_mat.index_select(0, actor) : at::Tensor();
    const at::Tensor categorical = category_table_.index_select(0, category.index_select(0, lane));
    const at::Tensor key_value = DirectLinear(lane_embed_(RotateRows(vectors, frames), categorical),
                                              edge_weight_, edge_bias_);
    at::Tensor pass_aggregate =
        aggregate.narrow(0, pass.first_group, pass.end_group - pass.first_group);
    AttendOverEdges(query, actor, key_value.narrow(1, 0, dim), key_value.narrow(1, dim, dim),
                    actor - pass.first_group, options_.num_heads,
                    is_training() ? options_.dropout : 0.0, pass_aggregate);
  }
  const at::Tensor update = GatedUpdate(aggregate, lin_ih_->weight, lin_ih_->bias,
                                        node.narrow(1, dim, dim), node.narrow(1, 2 * dim, dim));
  const at::Tensor out =
      x_actor + DropoutIf(ApplyLinear(out_proj_, update), options_.dropout, is_training());
  return out + ApplyFeedForward(mlp_, ApplyNorm(*norm2_, out));
}

LocalEncoderImpl::LocalEncoderImpl(const HivtOptions& options)
    : options_(options),
      aa_encoder_(register_module("aa_encoder", AAEncoder(options))),
      temporal_encoder_(register_module("temporal_encoder", TemporalEncoder(options))),
      al_encoder_(register_module("al_encoder", ALEncoder(options))) {}

void LocalEncoderImpl::Pack() {
  aa_encoder_->Pack();
  temporal_encoder_->Pack();
  al_encoder_->Pack();
}

at::Tensor LocalEncoderImpl::forward(const HivtInput& input, const at::Tensor& rotate_mat,
                                     TensorDict* intermediates) {
  const int64_t num_agents = input.x.size(0);
  // The lane encoder's own radius filter, with map_radius (docs/spec/preprocessing.md 7.5).
  const at::Tensor lane_pairs_in_radius =
      at::linalg_vector_norm(input.lane_actor_vectors, 2, {-1}).lt(options_.map_radius);
  if (intermediates != nullptr) {
    return EncodeAgents(input, rotate_mat, lane_pairs_in_radius, AgentRange{0, num_agents},
                        intermediates);
  }
  // Each agent's local embedding reads only raw inputs of other agents and lanes, so agents
  // split into passes freely: passes bound the working set (max_local_rows_per_pass), and in
  // inference the passes run on the intra-op threads, one forward of small operations per core
  // rather than each small operation split across cores.
  const int64_t steps = options_.historical_steps;
  const bool on_threads =
      !at::GradMode::is_enabled() && !at::in_parallel_region() && input.x.device().is_cpu();
  const int64_t by_rows = (num_agents * steps + options_.max_local_rows_per_pass - 1) /
                          options_.max_local_rows_per_pass;
  const int64_t threads = on_threads ? at::get_num_threads() : 1;
  const int64_t num_passes = std::min(num_agents, std::max(by_rows, threads));
  if (num_passes <= 1) {
    return EncodeAgents(input, rotate_mat, lane_pairs_in_radius, AgentRange{0, num_agents},
                        nullptr);
  }
  std::vector<at::Tensor> parts(num_passes);
  const auto encode = [&](int64_t begin, int64_t end) {
    for (int64_t p = begin; p < end; ++p) {
      const AgentRange agents{num_agents * p / num_passes, num_agents * (p + 1) / num_passes};
      parts[p] = EncodeAgents(input, rotate_mat, lane_pairs_in_radius, agents, nullptr);
    }
  };
  if (threads > 1) {
    at::parallel_for(0, num_passes, 1, [&](int64_t begin, int64_t end) {
      c10::InferenceMode worker_guard;  // thread-local: the workers do not inherit it
      encode(begin, end);
    });
  } else {
    encode(0, num_passes);
  }
  return at::cat(parts);
}

at::Tensor LocalEncoderImpl::EncodeAgents(const HivtInput& input, const at::Tensor& rotate_mat,
                                          const at::Tensor& lane_pairs_in_radius,
                                          const AgentRange& agents, TensorDict* intermediates) {
  const int64_t steps = options_.historical_steps;
  const StepGraph graph = BuildStepGraph(input, steps, options_.local_radius, agents);
  const at::Tensor aa_embed =
      aa_encoder_(input.x, graph, agents, input.bos_mask, rotate_mat, input.agent_type);
  if (intermediates != nullptr) {
    intermediates->emplace_back("aa_embed", aa_embed);
    intermediates->emplace_back("aa_edge_index", graph.edge_index);
    std::vector<int64_t> ptr{0};
    ptr.insert(ptr.end(), graph.step_ends.begin(), graph.step_ends.end());
    intermediates->emplace_back("aa_edge_ptr", at::tensor(ptr));
  }
  const at::Tensor temporal_embed = temporal_encoder_(
      aa_embed, input.padding_mask.narrow(0, agents.first, agents.size()).narrow(1, 0, steps),
      intermediates);
  const at::Tensor kept =
      at::logical_and(lane_pairs_in_radius, TargetsIn(input.lane_actor_index, agents))
          .nonzero()
          .squeeze(1);
  const at::Tensor al_edge_index = input.lane_actor_index.index_select(1, kept);
  if (intermediates != nullptr) intermediates->emplace_back("al_edge_index", al_edge_index);
  const at::Tensor local_edge_index =
      al_edge_index - at::tensor({int64_t{0}, agents.first}, al_edge_index.options()).view({2, 1});
  const at::Tensor local_embed = al_encoder_(
      temporal_embed, input, local_edge_index, input.lane_actor_vectors.index_select(0, kept),
      rotate_mat.defined() ? rotate_mat.narrow(0, agents.first, agents.size()) : rotate_mat);
  if (intermediates != nullptr) intermediates->emplace_back("local_embed", local_embed);
  return local_embed;
}

}  // namespace hivt::model
