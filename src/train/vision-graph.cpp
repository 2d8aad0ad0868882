#include "train/vision-graph.h"

#include <edgevln/edgevln.h>

#include <cmath>
#include <cstring>

#include "common/splitmix64.h"
#include "common/strings.h"
#include "ggml-cpu.h"
#include "train/differentiable-ops.h"
#include "train/projector-graph.h"
#include "train/training-graph.h"

namespace edgevln::train {

namespace {

constexpr size_t kGraphNodes = 16384;

const char* kLayerTensors[] = {"attn_q.weight", "attn_q.bias", "attn_k.weight",   "attn_k.bias",
                               "attn_v.weight", "attn_v.bias", "attn_out.weight", "attn_out.bias",
                               "ln1.weight",    "ln1.bias",    "ln2.weight",      "ln2.bias",
                               "ffn_up.weight", "ffn_up.bias", "ffn_down.weight", "ffn_down.bias"};

}  // namespace

VisionWeights::VisionWeights(const model::GgufFile& file)
    : config_(model::read_vision_config(file)),
      tensors_(
          file, [](const std::string& name) { return holds(name); }, "vision weights") {}

bool VisionWeights::holds(const std::string& name) {
  return starts_with(name, "v.") || starts_with(name, "mm.");
}

ggml_tensor* VisionWeights::find(const std::string& name) const {
  ggml_tensor* t = tensors_.find(name);
  if (!t) throw Error("vision trainer: the vision file has no tensor '" + name + "'");
  return t;
}

std::vector<ggml_tensor*> VisionWeights::tower() const {
  std::vector<ggml_tensor*> used = {find("v.patch_embd.weight"), find("v.patch_embd.bias"),
                                    find("v.position_embd.weight")};
  for (ggml_tensor* t : layers(0)) used.push_back(t);
  return used;
}

std::vector<ggml_tensor*> VisionWeights::layers(uint32_t first) const {
  std::vector<ggml_tensor*> used;
  for (uint32_t l = first; l < config_.feature_layer; ++l)
    for (const char* suffix : kLayerTensors)
      used.push_back(find(model::vision_layer_tensor(l, suffix)));
  return used;
}

std::vector<ggml_tensor*> VisionWeights::end_from(uint32_t first) const {
  std::vector<ggml_tensor*> used = layers(first);
  for (ggml_tensor* t : projector()) used.push_back(t);
  return used;
}

std::vector<ggml_tensor*> VisionWeights::projector() const {
  return {find("mm.0.weight"), find("mm.0.bias"), find("mm.2.weight"), find("mm.2.bias")};
}

LabelHeads::LabelHeads(const std::vector<LabelGroup>& groups, int dim, uint64_t seed)
    : groups_(groups) {
  ggml_init_params params = {ggml_tensor_overhead() * (2 * groups.size() + 1), nullptr, true};
  ctx_ = ggml_init(params);
  for (const LabelGroup& g : groups) {
    const int64_t classes = static_cast<int64_t>(g.classes.size());
    ggml_tensor* w = ggml_new_tensor_2d(ctx_, GGML_TYPE_F32, dim, classes);
    ggml_set_name(w, (g.name + ".weight").c_str());
    ggml_tensor* b = ggml_new_tensor_1d(ctx_, GGML_TYPE_F32, classes);
    ggml_set_name(b, (g.name + ".bias").c_str());
    tensors_.push_back(w);
    tensors_.push_back(b);
  }
  buffer_ = ggml_backend_alloc_ctx_tensors_from_buft(ctx_, ggml_backend_cpu_buffer_type());
  if (!buffer_) {
    ggml_free(ctx_);
    throw Error("vision trainer: cannot allocate the label heads");
  }
  // Uniform with standard deviation 1/sqrt(dim) (nn.Linear's scale), biases zero.
  uint64_t state = seed ^ 0x6C8E9CF570932BD5ull;
  const float bound = std::sqrt(3.0f / static_cast<float>(dim));
  for (ggml_tensor* t : tensors_) {
    float* data = f32_data(t);
    const bool weight = ggml_n_dims(t) == 2;
    for (int64_t i = 0; i < ggml_nelements(t); ++i)
      data[i] = weight ? bound * (2.0f * static_cast<float>(splitmix64(&state) >> 40) /
                                      static_cast<float>(1ull << 24) -
                                  1.0f)
                       : 0.0f;
  }
}

LabelHeads::~LabelHeads() {
  ggml_backend_buffer_free(buffer_);
  ggml_free(ctx_);
}

std::vector<float> cut_patches(const std::vector<float>& planes, const model::VisionConfig& c) {
  const int size = static_cast<int>(c.image_size), p = static_cast<int>(c.patch_size);
  const int grid = static_cast<int>(c.patch_grid()), column = 3 * p * p;
  if (planes.size() != static_cast<size_t>(3) * size * size)
    throw Error("vision trainer: " + std::to_string(planes.size()) +
                " preprocessed floats, expected 3 x " + std::to_string(size) + " x " +
                std::to_string(size));
  std::vector<float> out(static_cast<size_t>(column) * grid * grid);
  for (int row = 0; row < grid; ++row)
    for (int col = 0; col < grid; ++col) {
      float* dst = &out[static_cast<size_t>(row * grid + col) * column];
      for (int ch = 0; ch < 3; ++ch)
        for (int kh = 0; kh < p; ++kh)
          std::memcpy(
              dst + (ch * p + kh) * p,
              &planes[(static_cast<size_t>(ch) * size + static_cast<size_t>(row * p + kh)) * size +
                      static_cast<size_t>(col * p)],
              static_cast<size_t>(p) * sizeof(float));
    }
  return out;
}

ggml_tensor* tower_layer(ggml_context* ctx, const VisionWeights& weights, uint32_t layer,
                         ggml_tensor* x) {
  const model::VisionConfig& c = weights.config();
  const int64_t width = x->ne[0], patches = x->ne[1], f = x->ne[2];
  const int64_t heads = c.n_head, head_dim = width / heads;
  auto lw = [&](const char* suffix) {
    return weights.find(model::vision_layer_tensor(layer, suffix));
  };
  auto affine = [&](const char* name, ggml_tensor* in) {
    return ggml_add(ctx, ggml_mul_mat(ctx, lw((std::string(name) + ".weight").c_str()), in),
                    lw((std::string(name) + ".bias").c_str()));
  };
  const float scale = 1.0f / std::sqrt(static_cast<float>(head_dim));
  ggml_tensor* h = layer_norm(ctx, x, lw("ln1.weight"), lw("ln1.bias"), c.layer_norm_eps);
  ggml_tensor* q = ggml_reshape_4d(ctx, affine("attn_q", h), head_dim, heads, patches, f);
  ggml_tensor* k = ggml_reshape_4d(ctx, affine("attn_k", h), head_dim, heads, patches, f);
  ggml_tensor* v = ggml_reshape_4d(ctx, affine("attn_v", h), head_dim, heads, patches, f);
  q = ggml_permute(ctx, q, 0, 2, 1, 3);  // [head_dim, patches, heads, frames]
  k = ggml_permute(ctx, k, 0, 2, 1, 3);
  v = permuted(ctx, v, 1, 2, 0, 3);  // [patches, head_dim, heads, frames]
  ggml_tensor* scores = ggml_soft_max_ext(ctx, ggml_mul_mat(ctx, k, q), nullptr, scale, 0.0f);
  ggml_tensor* attended = ggml_mul_mat(ctx, v, scores);  // [head_dim, patches, heads, frames]
  attended = permuted(ctx, attended, 0, 2, 1, 3);
  attended = ggml_reshape_3d(ctx, attended, width, patches, f);
  x = ggml_add(ctx, x, affine("attn_out", attended));
  h = layer_norm(ctx, x, lw("ln2.weight"), lw("ln2.bias"), c.layer_norm_eps);
  return ggml_add(ctx, x, affine("ffn_down", gelu(ctx, affine("ffn_up", h), c.tower_gelu)));
}

VisionGraph build_vision_graph(const VisionWeights& weights, const LabelHeads& heads, int frames,
                               bool backward, const std::vector<ggml_tensor*>& trainable) {
  const model::VisionConfig& c = weights.config();
  const GraphContext fresh = new_graph_context(kGraphNodes, backward);
  VisionGraph g;
  g.ctx = fresh.ctx;
  g.graph = fresh.graph;
  ggml_context* ctx = g.ctx;
  const int64_t p = c.patch_size, grid = c.patch_grid(), patches = grid * grid;
  const int64_t width = c.width, tokens = c.tokens_per_frame(), dim = c.projection_dim, f = frames;
  if (backward)
    for (ggml_tensor* t : trainable) ggml_set_param(t);

  g.patches = new_input(ctx, GGML_TYPE_F32, 3 * p * p, patches, f, "patches");
  g.pooling = new_input(ctx, GGML_TYPE_F32, patches, tokens, 1, "pooling");
  auto w = [&](const std::string& name) { return weights.find(name); };

  // ggml_conv_2d's im2col is F16, so the encoder multiplies F16 patches by the kernel rounded
  // to F16: the same products here (mul_mat rounds the F32 patches to F16 as im2col does).
  ggml_tensor* kernel = ggml_cast(
      ctx, ggml_reshape_2d(ctx, w("v.patch_embd.weight"), 3 * p * p, width), GGML_TYPE_F16);
  ggml_tensor* x = ggml_mul_mat(ctx, kernel, g.patches);  // [width, patches, frames]
  x = ggml_add(ctx, ggml_add(ctx, x, w("v.patch_embd.bias")),
               ggml_reshape_2d(ctx, w("v.position_embd.weight"), width, patches));
  for (uint32_t l = 0; l < c.feature_layer; ++l) x = tower_layer(ctx, weights, l, x);
  g.pooled = project_and_pool(ctx, weights, x, g.pooling);  // [dim, tokens, f]
  ggml_set_name(g.pooled, "pooled");
  ggml_set_output(g.pooled);

  ggml_tensor* rows = ggml_reshape_2d(ctx, g.pooled, dim, tokens * f);
  // A frame's row: the mean of its tokens (sum_rows, whose backward is general).
  ggml_tensor* frame_rows =
      ggml_reshape_2d(ctx,
                      ggml_scale(ctx, ggml_sum_rows(ctx, permuted(ctx, g.pooled, 1, 0, 2, 3)),
                                 1.0f / static_cast<float>(tokens)),
                      dim, f);
  const auto& groups = heads.groups();
  for (size_t i = 0; i < groups.size(); ++i) {
    const int64_t classes = static_cast<int64_t>(groups[i].classes.size());
    const int64_t n = groups[i].per_frame ? f : tokens * f;
    ggml_tensor* in = groups[i].per_frame ? frame_rows : rows;
    ggml_tensor* logits =
        ggml_add(ctx, ggml_mul_mat(ctx, heads.tensors()[2 * i], in), heads.tensors()[2 * i + 1]);
    ggml_set_output(logits);
    ggml_tensor* target = ggml_new_tensor_2d(ctx, GGML_TYPE_F32, classes, n);
    ggml_set_name(target, ("target." + groups[i].name).c_str());
    ggml_set_input(target);
    ggml_tensor* ce = ggml_cross_entropy_loss(ctx, logits, target);
    g.loss = g.loss ? ggml_add(ctx, g.loss, ce) : ce;
    g.targets.push_back(target);
    g.logits.push_back(logits);
  }
  expand_loss(ctx, g.graph, g.loss, backward, trainable);
  return g;
}

void free_vision_graph(VisionGraph& graph) {
  if (graph.ctx) ggml_free(graph.ctx);
  graph = {};
}

}  // namespace edgevln::train
