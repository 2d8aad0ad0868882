#include "train/projector-graph.h"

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
void build_into(ProjectorGraph& g, const VisionWeights& weights, int frames, bool backward) {
  const model::VisionConfig& c = weights.config();
  const std::vector<ggml_tensor*> trainable = weights.projector();
  if (backward)
    for (ggml_tensor* t : trainable) ggml_set_param(t);
  const int64_t patches = c.patch_grid() * c.patch_grid(), tokens = c.tokens_per_frame();
  g.features = new_input(g.ctx, GGML_TYPE_F32, c.width, patches, frames, "features");
  g.pooling = new_input(g.ctx, GGML_TYPE_F32, patches, tokens, 1, "pooling");
  g.upstream = new_input(g.ctx, GGML_TYPE_F32, c.projection_dim, tokens, frames, "upstream");
  g.pooled = project_and_pool(g.ctx, weights, g.features, g.pooling);
  ggml_set_name(g.pooled, "pooled");
  ggml_set_output(g.pooled);
  g.loss = ggml_sum(g.ctx, ggml_mul(g.ctx, g.pooled, g.upstream));
  expand_loss(g.ctx, g.graph, g.loss, backward, trainable);
}

}  // namespace

ProjectorGraph build_projector_graph(const VisionWeights& weights, int frames, bool backward) {
  const GraphContext fresh = new_graph_context(kGraphNodes, backward);
  ProjectorGraph g;
  g.ctx = fresh.ctx;
  g.graph = fresh.graph;
  try {
    build_into(g, weights, frames, backward);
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
