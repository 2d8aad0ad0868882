// The vision path of the inference encoder (src/vision/vision-encoder.cpp) as a training graph
// over a batch of frames, op for op: the patch convolution as one matmul over patches cut on
// the host (stride = kernel, so the same products, in F16 as ggml_conv_2d's), position embedding,
// the feature layers' blocks, the mlp2x_gelu projector and the bilinear pooling. LayerNorm and both
// GELU forms are composed (differentiable-ops.h). On top, linear label heads read the pooled rows,
// the rows the LLM reads, and their cross-entropies are the loss.
#pragma once

#include <string>
#include <vector>

#include "ggml.h"
#include "model/backbone-format.h"
#include "train/f32-tensors.h"
#include "train/vision-labels.h"

namespace edgevln::train {

// The trainable copy of a vision GGUF: every tensor as F32.
class VisionWeights {
 public:
  explicit VisionWeights(const model::GgufFile& file);

  const model::VisionConfig& config() const { return config_; }
  const std::vector<ggml_tensor*>& tensors() const { return tensors_.all(); }  // file order
  ggml_tensor* find(const std::string& name) const;  // throws naming the tensor
  // Whether a tensor name is a vision file's ("v." tower, "mm." projector).
  static bool holds(const std::string& name);
  // The tower tensors the encoder runs: patch and position embeddings and the feature layers'
  // blocks (a stored layer past feature_layer is not).
  std::vector<ggml_tensor*> tower() const;
  // The blocks of feature layers first..feature_layer-1.
  std::vector<ggml_tensor*> layers(uint32_t first) const;
  // layers(first), then the projector: what trains with the LLM from layer `first` on.
  std::vector<ggml_tensor*> end_from(uint32_t first) const;
  std::vector<ggml_tensor*> projector() const;

 private:
  model::VisionConfig config_;
  F32Tensors tensors_;
};

// Linear heads on the pooled rows, one per label group: "<group>.weight" [dim, classes] and
// "<group>.bias" [classes], in one CPU buffer.
class LabelHeads {
 public:
  LabelHeads(const std::vector<LabelGroup>& groups, int dim, uint64_t seed);
  ~LabelHeads();
  LabelHeads(const LabelHeads&) = delete;
  LabelHeads& operator=(const LabelHeads&) = delete;

  const std::vector<LabelGroup>& groups() const { return groups_; }
  const std::vector<ggml_tensor*>& tensors() const { return tensors_; }  // weight, bias per group

 private:
  std::vector<LabelGroup> groups_;
  ggml_context* ctx_ = nullptr;
  ggml_backend_buffer_t buffer_ = nullptr;
  std::vector<ggml_tensor*> tensors_;
};

// Cuts a preprocessed frame (3 planes of size x size, preprocess_image) into the patch
// convolution's columns: [3 p p, grid^2] with column t = row * grid + col holding
// (channel, kernel row, kernel column), the order of ggml_im2col and of the kernel's flattening.
std::vector<float> cut_patches(const std::vector<float>& planes, const model::VisionConfig& config);

// Tower block `layer` (pre-LayerNorm attention, then the MLP) on x [width, patches, frames].
ggml_tensor* tower_layer(ggml_context* ctx, const VisionWeights& weights, uint32_t layer,
                         ggml_tensor* x);

struct VisionGraph {
  ggml_context* ctx = nullptr;
  ggml_cgraph* graph = nullptr;
  ggml_tensor* patches = nullptr;     // [3 p p, grid^2, frames]
  ggml_tensor* pooling = nullptr;     // [grid^2, tokens]: bilinear_pooling_weights
  ggml_tensor* pooled = nullptr;      // [dim, tokens, frames]: the encoder's output rows
  std::vector<ggml_tensor*> targets;  // per group [classes, rows of the group]
  std::vector<ggml_tensor*> logits;   // likewise
  ggml_tensor* loss = nullptr;        // sum over groups of the mean cross-entropy
};

// `trainable`: the tensors whose gradients the graph computes (with `backward`).
VisionGraph build_vision_graph(const VisionWeights& weights, const LabelHeads& heads, int frames,
                               bool backward, const std::vector<ggml_tensor*>& trainable);
void free_vision_graph(VisionGraph& graph);

}  // namespace edgevln::train
