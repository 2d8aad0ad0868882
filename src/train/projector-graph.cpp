#include "train/projector-graph.h"

#include <edgevln/edgevln.h>

#include <string>

#include "train/differentiable-ops.h"
#include "train/training-graph.h"

namespace edgevln::train {

namespace {

constexpr size_t kGraphNodes = 256;

}  // namespace

ggml_tensor* project_and_pool(ggml_context* ctx, const VisionWeights& weights,
                              ggml_tensor* features, ggml_tensor* pooling) {
  const model::VisionConfig& c = weights.config();
  ggml_tensor* y = ggml_add(ctx, ggml_mul_mat(ctx, weights.find("mm.0.weight"), features),
                            weights.find("mm.0.bias"));
  y = ggml_add(ctx, ggml_mul_mat(ctx, weights.find("mm.2.weight"), gelu(ctx, y, c.projector_gelu)),
               weights.find("mm.2.bias"));  // [dim, patches, frames]
  // Pooling per frame: the pooling matrix is the broadcast operand.
  ggml_tensor* by_patch = permuted(ctx, y, 1, 0, 2, 3);          // [patches, dim, f]
  ggml_tensor* pooled_t = ggml_mul_mat(ctx, pooling, by_patch);  // [tokens, dim, f]
  return permuted(ctx, pooled_t, 1, 0, 2, 3);                    // [dim, tokens, f]
}

namespace {

// The graph's tensors into `g`, whose context and graph are made.
void build_into(ProjectorGraph& g, const VisionWeights& weights, int frames, bool backward,
                uint32_t first_layer) {
  const model::VisionConfig& c = weights.config();
  if (first_layer > c.feature_layer)
    throw Error("projector graph: tower layer " + std::to_string(first_layer) +
                " is past the feature layer " + std::to_string(c.feature_layer));
  g.trained = weights.end_from(first_layer);
  if (backward)
    for (ggml_tensor* t : g.trained) ggml_set_param(t);
  const int64_t patches = c.patch_grid() * c.patch_grid(), tokens = c.tokens_per_frame();
  g.features = new_input(g.ctx, GGML_TYPE_F32, c.width, patches, frames, "features");
  g.pooling = new_input(g.ctx, GGML_TYPE_F32, patches, tokens, 1, "pooling");
  g.upstream = new_input(g.ctx, GGML_TYPE_F32, c.projection_dim, tokens, frames, "upstream");
  ggml_tensor* x = g.features;
  for (uint32_t l = first_layer; l < c.feature_layer; ++l) x = tower_layer(g.ctx, weights, l, x);
  g.pooled = project_and_pool(g.ctx, weights, x, g.pooling);
  ggml_set_name(g.pooled, "pooled");
  ggml_set_output(g.pooled);
  g.loss = ggml_sum(g.ctx, ggml_mul(g.ctx, g.pooled, g.upstream));
  expand_loss(g.ctx, g.graph, g.loss, backward, g.trained);
}

}  // namespace

ProjectorGraph build_projector_graph(const VisionWeights& weights, int frames, bool backward,
                                     uint32_t first_layer) {
  const uint32_t feature_layer = weights.config().feature_layer;
  const size_t layers = first_layer < feature_layer ? feature_layer - first_layer : 0;
  // A tower layer with its backward takes about 150 nodes (tanh GELU; 190 with erf).
  const GraphContext fresh = new_graph_context(kGraphNodes + 256 * layers, backward);
  ProjectorGraph g;
  g.ctx = fresh.ctx;
  g.graph = fresh.graph;
  try {
    build_into(g, weights, frames, backward, first_layer);
  } catch (...) {
    free_projector_graph(g);
    throw;
  }
  return g;
}

void free_projector_graph(ProjectorGraph& graph) {
  if (graph.ctx) ggml_free(graph.ctx);
  graph = {};
}

}  // namespace edgevln::train
