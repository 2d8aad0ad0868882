// The end of the vision side as a training graph over frames whose hidden state entering a tower
// layer is given: the last tower layers (none by default), the projector and the pooling, what
// the backbone trainer runs when it trains them with the LLM. The LLM's backward gives the
// gradient of the loss at each image row; a row is one pooled token of one frame, so the
// trained tensors' gradients are the backward of sum(pooled * upstream), where upstream holds
// each row's gradient at its (frame, token), summed where a row is used twice.
#pragma once

#include <vector>

#include "ggml.h"
#include "train/vision-graph.h"

namespace edgevln::train {

// mlp2x_gelu then the bilinear pooling per frame, the inference encoder's function (its GELU
// composed from differentiable ops, differentiable-ops.h; equal within 1e-5 of the largest row
// value): `features` [width, patches, frames], `pooling` [patches, tokens] -> [dim, tokens,
// frames].
ggml_tensor* project_and_pool(ggml_context* ctx, const VisionWeights& weights,
                              ggml_tensor* features, ggml_tensor* pooling);

struct ProjectorGraph {
  ggml_context* ctx = nullptr;
  ggml_cgraph* graph = nullptr;
  std::vector<ggml_tensor*> trained;  // the tower layers' tensors, then the projector's
  ggml_tensor* features = nullptr;    // [width, patches, frames]: entering layer first_layer
  ggml_tensor* pooling = nullptr;     // [patches, tokens]: bilinear_pooling_weights
  ggml_tensor* upstream = nullptr;    // [dim, tokens, frames]: the loss's gradient at the rows
  ggml_tensor* pooled = nullptr;      // [dim, tokens, frames]: the image rows
  ggml_tensor* loss = nullptr;        // sum(pooled * upstream)
};

// Tower layers first_layer..feature_layer-1 (first_layer = feature_layer: none), then the
// projector. With `backward`, their tensors (VisionWeights::layers(first_layer), then
// VisionWeights::projector) are parameters and the graph holds their gradients.
ProjectorGraph build_projector_graph(const VisionWeights& weights, int frames, bool backward,
                                     uint32_t first_layer);
void free_projector_graph(ProjectorGraph& graph);

}  // namespace edgevln::train
