#include "model/global_interactor.h"

#include <ATen/ATen.h>

#include "model/batched_matmul.h"
#include "model/graph_ops.h"
#include "model/local_encoder.h"
#include "model/row_ops.h"
#include "model/sequential_layers.h"

namespace hivt::model {
namespace {

using torch::nn::LayerNorm;
using torch::nn::LayerNormOptions;
using torch::nn::Linear;

}  // namespace

GlobalInteractorLayerImpl::GlobalInteractorLayerImpl(int64_t embed_dim, int64_t num_heads,
                                                     double dropout, int64_t max_edges_per_pass)
    : embed_dim_(embed_dim),
      num_heads_(num_heads),
      dropout_(dropout),
      max_edges_per_pass_(max_edges_per_pass),
      lin_q_node_(register_module("lin_q_node", Linear(embed_dim, embed_dim))),
      lin_k_node_(register_module("lin_k_node", Linear(embed_dim, embed_dim))),
      lin_k_edge_(register_module("lin_k_edge", Linear(embed_dim, embed_dim))),
      lin_v_node_(register_module("lin_v_node", Linear(embed_dim, embed_dim))),
      lin_v_edge_(register_module("lin_v_edge", Linear(embed_dim, embed_dim))),
      lin_self_(register_module("lin_self", Linear(embed_dim, embed_dim))),
      lin_ih_(register_module("lin_ih", Linear(embed_dim, embed_dim))),
      lin_hh_(register_module("lin_hh", Linear(embed_dim, embed_dim))),
      out_proj_(register_module("out_proj", Linear(embed_dim, embed_dim))),
      norm1_(register_module("norm1", LayerNorm(LayerNormOptions({embed_dim})))),
      norm2_(register_module("norm2", LayerNorm(LayerNormOptions({embed_dim})))),
      mlp_(register_module("mlp", FeedForward(embed_dim, dropout))) {}

void GlobalInteractorLayerImpl::Pack() {
  node_weight_ = at::cat({lin_q_node_->weight, lin_k_node_->weight, lin_v_node_->weight,
                          lin_hh_->weight, lin_self_->weight});
  node_bias_ = at::cat(
      {lin_q_node_->bias, lin_k_node_->bias, lin_v_node_->bias, lin_hh_->bias, lin_self_->bias});
  edge_weight_ = at::cat({lin_k_edge_->weight, lin_v_edge_->weight});
  edge_bias_ = at::cat({lin_k_edge_->bias, lin_v_edge_->bias});
}

at::Tensor GlobalInteractorLayerImpl::forward(const at::Tensor& x, const at::Tensor& edge_index,
                                              const at::Tensor& edge_attr) {
  const int64_t num_agents = x.size(0);
  const int64_t dim = embed_dim_;
  // q | k_node | v_node | hh | self, per agent; keys and values gather the node part per edge.
  const at::Tensor node = DirectLinear(ApplyNorm(*norm1_, x), node_weight_, node_bias_);
  at::Tensor aggregate = at::zeros({num_agents, dim}, x.options());
  at::Tensor sources = edge_index.select(0, 0);
  at::Tensor targets = edge_index.select(0, 1);
  at::Tensor attrs = edge_attr;
  const TargetPlan plan = PlanByTarget(targets, num_agents, max_edges_per_pass_);
  if (plan.order.defined()) {
    sources = sources.index_select(0, plan.order);
    targets = targets.index_select(0, plan.order);
    attrs = attrs.index_select(0, plan.order);
  }
  for (const EdgePass& pass : plan.passes) {
    const int64_t num_edges = pass.end_edge - pass.first_edge;
    if (num_edges == 0) continue;
    const at::Tensor source = sources.narrow(0, pass.first_edge, num_edges);
    const at::Tensor target = targets.narrow(0, pass.first_edge, num_edges);
    const at::Tensor edge =
        DirectLinear(attrs.narrow(0, pass.first_edge, num_edges), edge_weight_, edge_bias_);
    const at::Tensor source_node = node.narrow(1, dim, 2 * dim).index_select(0, source);
    const at::Tensor key = source_node.narrow(1, 0, dim) + edge.narrow(1, 0, dim);
    const at::Tensor value = source_node.narrow(1, dim, dim) + edge.narrow(1, dim, dim);
    at::Tensor pass_aggregate =
        aggregate.narrow(0, pass.first_group, pass.end_group - pass.first_group);
    AttendOverEdges(node.narrow(1, 0, dim), target, key, value, target - pass.first_group,
                    num_heads_, is_training() ? dropout_ : 0.0, pass_aggregate);
  }
  const at::Tensor update = GatedUpdate(aggregate, lin_ih_->weight, lin_ih_->bias,
                                        node.narrow(1, 3 * dim, dim), node.narrow(1, 4 * dim, dim));
  const at::Tensor out = x + DropoutIf(DirectLinear(update, out_proj_->weight, out_proj_->bias),
                                       dropout_, is_training());
  return out + ApplyFeedForward(mlp_, ApplyNorm(*norm2_, out));
}

GlobalInteractorImpl::GlobalInteractorImpl(const HivtOptions& options)
    : options_(options),
      norm_(LayerNorm(LayerNormOptions({options.embed_dim}))),
      multihead_proj_(Linear(options.embed_dim, options.num_modes * options.embed_dim)) {
  if (options.rotate) {
    rel_embed_multiple_ = register_module(
        "rel_embed",
        MultipleInputEmbedding(std::vector<int64_t>{options.edge_dim, options.edge_dim},
                               options.embed_dim));
  } else {
    rel_embed_single_ =
        register_module("rel_embed", SingleInputEmbedding(options.edge_dim, options.embed_dim));
  }
  global_interactor_layers_ = register_module("global_interactor_layers", torch::nn::ModuleList());
  for (int64_t l = 0; l < options.num_global_layers; ++l) {
    layers_.push_back(GlobalInteractorLayer(options.embed_dim, options.num_heads, options.dropout,
                                            options.max_edges_per_pass));
    global_interactor_layers_->push_back(layers_.back());
  }
  register_module("norm", norm_);
  register_module("multihead_proj", multihead_proj_);
}

void GlobalInteractorImpl::Pack() {
  if (rel_embed_multiple_) rel_embed_multiple_->Pack();
  for (GlobalInteractorLayer& layer : layers_) layer->Pack();
}

at::Tensor GlobalInteractorImpl::forward(const HivtInput& input, const at::Tensor& local_embed,
                                         const at::Tensor& rotate_mat, TensorDict* intermediates) {
  const int64_t now = options_.historical_steps - 1;
  const int64_t num_agents = local_embed.size(0);
  // Every pair of agents observed now, with no radius.
  const at::Tensor observed = input.padding_mask.select(1, now).logical_not();
  const at::Tensor all_source = input.edge_index.select(0, 0);
  const at::Tensor all_target = input.edge_index.select(0, 1);
  const at::Tensor kept =
      at::logical_and(observed.index_select(0, all_source), observed.index_select(0, all_target))
          .nonzero()
          .squeeze(1);
  const at::Tensor edge_index = input.edge_index.index_select(1, kept);
  const at::Tensor source = edge_index.select(0, 0);
  const at::Tensor target = edge_index.select(0, 1);
  const at::Tensor positions_now = input.positions.select(1, now);
  const at::Tensor rel_pos =
      positions_now.index_select(0, source) - positions_now.index_select(0, target);  // [E, 2]
  at::Tensor rel_embed;
  if (rotate_mat.defined()) {
    const at::Tensor rel_theta =
        input.rotate_angles.index_select(0, source) - input.rotate_angles.index_select(0, target);
    // Relative position in the target's frame and relative heading as (cos, sin).
    const at::Tensor heading = at::stack({rel_theta.cos(), rel_theta.sin()}, 1);
    const at::Tensor rotated_pos =
        RotateRows(rel_pos.unsqueeze(1), rotate_mat.index_select(0, target));
    rel_embed = rel_embed_multiple_(at::cat({rotated_pos, heading}, 1));
  } else {
    rel_embed = rel_embed_single_(rel_pos);
  }
  if (intermediates != nullptr) {
    intermediates->emplace_back("global_edge_index", edge_index);
    intermediates->emplace_back("global_rel_embed", rel_embed);
  }
  at::Tensor x = local_embed;
  std::vector<at::Tensor> layer_outputs;
  for (GlobalInteractorLayer& layer : layers_) {
    x = layer(x, edge_index, rel_embed);
    if (intermediates != nullptr) layer_outputs.push_back(x);
  }
  const at::Tensor global_embed =
      DirectLinear(ApplyNorm(*norm_, x), multihead_proj_->weight, multihead_proj_->bias)
          .view({num_agents, options_.num_modes, options_.embed_dim})
          .transpose(0, 1);
  if (intermediates != nullptr) {
    intermediates->emplace_back("global_layers", at::stack(layer_outputs));
    intermediates->emplace_back("global_embed", global_embed);
  }
  return global_embed;
}

}  // namespace hivt::model
