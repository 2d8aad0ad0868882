#include "stop/head-graph.h"

#include <cmath>
#include <cstring>

#include "ggml-cpu.h"
#include "train/differentiable-ops.h"
#include "train/training-graph.h"

namespace edgevln::stop {

namespace {

constexpr size_t kGraphNodes = 4096;

ggml_tensor* input(ggml_context* ctx, ggml_type type, int64_t ne0, int64_t ne1, const char* name) {
  ggml_tensor* t =
      ne1 > 0 ? ggml_new_tensor_2d(ctx, type, ne0, ne1) : ggml_new_tensor_1d(ctx, type, ne0);
  ggml_set_name(t, name);
  ggml_set_input(t);
  return t;
}

ggml_tensor* affine(ggml_context* ctx, const HeadParameters& p, const std::string& name,
                    ggml_tensor* x) {
  return ggml_add(ctx, ggml_mul_mat(ctx, p.tensor(name + ".weight"), x), p.tensor(name + ".bias"));
}

ggml_tensor* layer_norm(ggml_context* ctx, const HeadParameters& p, const std::string& name,
                        ggml_tensor* x, float eps) {
  return train::layer_norm(ctx, x, p.tensor(name + ".weight"), p.tensor(name + ".bias"), eps);
}

ggml_tensor* mlp_logits(ggml_context* ctx, const HeadParameters& p, const HeadGraph& g, int rows) {
  const HeadConfig& c = p.config();
  ggml_tensor* x = nullptr;
  switch (c.kind) {
    case HeadKind::MlpVision:
    case HeadKind::MlpHidden:
    case HeadKind::MlpConcat:
      x = g.inputs[0];
      break;
    case HeadKind::MlpFilm: {
      ggml_tensor* film = affine(ctx, p, "film", g.inputs[1]);  // [2V, rows]
      const int64_t v = c.vision_width;
      ggml_tensor* gamma = ggml_cont(ctx, ggml_view_2d(ctx, film, v, rows, film->nb[1], 0));
      ggml_tensor* beta = ggml_cont(ctx, ggml_view_2d(ctx, film, v, rows, film->nb[1],
                                                      static_cast<size_t>(v) * sizeof(float)));
      x = ggml_add(ctx, ggml_add(ctx, g.inputs[0], ggml_mul(ctx, g.inputs[0], gamma)), beta);
      break;
    }
    case HeadKind::Latte:
      break;
  }
  for (size_t layer = 0; layer <= c.mlp_widths.size(); ++layer) {
    x = affine(ctx, p, "mlp." + std::to_string(layer), x);
    if (layer < c.mlp_widths.size()) x = ggml_relu(ctx, x);
  }
  return x;
}

ggml_tensor* latte_logits(ggml_context* ctx, const HeadParameters& p, const HeadGraph& g,
                          int rows) {
  const HeadConfig& c = p.config();
  const LatteShape& l = c.latte;
  const int64_t w = l.width, heads = l.heads, head_dim = w / heads;
  ggml_tensor* h = affine(ctx, p, "latte.in", g.inputs[0]);
  h = ggml_add(ctx, h, ggml_get_rows(ctx, p.tensor("latte.pos"), g.positions));
  const float scale = 1.0f / std::sqrt(static_cast<float>(head_dim));
  for (int b = 0; b < l.layers; ++b) {
    const std::string blk = "latte.blk." + std::to_string(b);
    ggml_tensor* a = layer_norm(ctx, p, blk + ".ln1", h, c.layer_norm_eps);
    ggml_tensor* qkv = affine(ctx, p, blk + ".attn_qkv", a);  // [3W, rows]
    const auto part = [&](int k) {
      ggml_tensor* v =
          ggml_view_2d(ctx, qkv, w, rows, qkv->nb[1], static_cast<size_t>(k * w) * sizeof(float));
      return ggml_reshape_3d(ctx, ggml_cont(ctx, v), head_dim, heads, rows);
    };
    ggml_tensor* q = ggml_cont(ctx, ggml_permute(ctx, part(0), 0, 2, 1, 3));    // [hd, rows, H]
    ggml_tensor* k = ggml_cont(ctx, ggml_permute(ctx, part(1), 0, 2, 1, 3));    // [hd, rows, H]
    ggml_tensor* v_t = ggml_cont(ctx, ggml_permute(ctx, part(2), 1, 2, 0, 3));  // [rows, hd, H]
    ggml_tensor* kq = ggml_soft_max_ext(ctx, ggml_mul_mat(ctx, k, q), g.mask, scale, 0.0f);
    ggml_tensor* kqv = ggml_mul_mat(ctx, v_t, kq);  // [hd, rows, H]
    ggml_tensor* merged = ggml_cont_2d(ctx, ggml_permute(ctx, kqv, 0, 2, 1, 3), w, rows);
    h = ggml_add(ctx, h, affine(ctx, p, blk + ".attn_out", merged));
    a = layer_norm(ctx, p, blk + ".ln2", h, c.layer_norm_eps);
    h = ggml_add(
        ctx, h,
        affine(ctx, p, blk + ".ffn_down", ggml_relu(ctx, affine(ctx, p, blk + ".ffn_up", a))));
  }
  return affine(ctx, p, "latte.out", layer_norm(ctx, p, "latte.out_norm", h, c.layer_norm_eps));
}

}  // namespace

HeadParameters::HeadParameters(const HeadConfig& config, const HeadWeights& weights)
    : config_(config) {
  const auto specs = head_parameters(config);
  ggml_init_params params = {ggml_tensor_overhead() * (specs.size() + 1), nullptr, true};
  ctx_ = ggml_init(params);
  for (const ParameterSpec& spec : specs) {
    ggml_tensor* t = spec.shape.size() == 1
                         ? ggml_new_tensor_1d(ctx_, GGML_TYPE_F32, spec.shape[0])
                         : ggml_new_tensor_2d(ctx_, GGML_TYPE_F32, spec.shape[0], spec.shape[1]);
    ggml_set_name(t, spec.name.c_str());
    all_.push_back(t);
    if (spec.trainable) trainable_.push_back(t);
    by_name_[spec.name] = t;
  }
  buffer_ = ggml_backend_alloc_ctx_tensors_from_buft(ctx_, ggml_backend_cpu_buffer_type());
  if (!buffer_) {
    ggml_free(ctx_);
    throw Error("stop head: cannot allocate the parameters");
  }
  set(weights);
}

HeadParameters::~HeadParameters() {
  ggml_backend_buffer_free(buffer_);
  ggml_free(ctx_);
}

ggml_tensor* HeadParameters::tensor(const std::string& name) const {
  const auto it = by_name_.find(name);
  if (it == by_name_.end()) throw Error("stop head: no parameter '" + name + "'");
  return it->second;
}

HeadWeights HeadParameters::weights() const {
  HeadWeights w;
  for (ggml_tensor* t : all_) {
    const auto* data = static_cast<const float*>(t->data);
    w.tensors.emplace_back(data, data + ggml_nelements(t));
  }
  return w;
}

void HeadParameters::set(const HeadWeights& weights) {
  if (weights.tensors.size() != all_.size())
    throw Error("stop head: " + std::to_string(weights.tensors.size()) +
                " weight tensors, expected " + std::to_string(all_.size()));
  for (size_t i = 0; i < all_.size(); ++i) {
    if (weights.tensors[i].size() != static_cast<size_t>(ggml_nelements(all_[i])))
      throw Error(std::string("stop head: tensor '") + all_[i]->name + "' has the wrong size");
    std::memcpy(all_[i]->data, weights.tensors[i].data(), ggml_nbytes(all_[i]));
  }
}

std::vector<int> graph_input_widths(const HeadConfig& c) {
  if (c.kind == HeadKind::MlpConcat) return {c.input_width()};
  std::vector<int> widths;
  for (InputGroup group : input_groups(c)) widths.push_back(group_width(c, group));
  return widths;
}

HeadGraph build_head_graph(const HeadParameters& p, int rows, bool backward) {
  const HeadConfig& c = p.config();
  HeadGraph g;
  const train::GraphContext fresh = train::new_graph_context(kGraphNodes, backward);
  g.ctx = fresh.ctx;
  g.graph = fresh.graph;
  ggml_context* ctx = g.ctx;
  for (int width : graph_input_widths(c))
    g.inputs.push_back(input(ctx, GGML_TYPE_F32, width, rows, "input"));
  g.targets = input(ctx, GGML_TYPE_F32, 1, rows, "targets");
  g.row_weights = input(ctx, GGML_TYPE_F32, 1, rows, "row_weights");
  if (c.kind == HeadKind::Latte) {
    g.positions = input(ctx, GGML_TYPE_I32, rows, 0, "positions");
    g.mask = input(ctx, GGML_TYPE_F32, rows, rows, "mask");
  }
  if (backward)
    for (ggml_tensor* t : p.trainable()) ggml_set_param(t);

  ggml_tensor* z =
      c.kind == HeadKind::Latte ? latte_logits(ctx, p, g, rows) : mlp_logits(ctx, p, g, rows);
  g.ranks = train::sigmoid(ctx, z);
  ggml_set_output(g.ranks);
  ggml_tensor* d = ggml_sub(ctx, g.ranks, g.targets);
  ggml_tensor* per_row = ggml_sqr(ctx, d);
  if (c.loss == Loss::AsymmetricMse)  // a rank above its target costs `asymmetry` times more
    per_row = ggml_add(ctx, per_row,
                       ggml_scale(ctx, ggml_sqr(ctx, ggml_relu(ctx, d)), c.asymmetry - 1.0f));
  g.loss = ggml_sum(ctx, ggml_mul(ctx, per_row, g.row_weights));
  train::expand_loss(ctx, g.graph, g.loss, backward, p.trainable());
  return g;
}

void free_head_graph(HeadGraph& graph) {
  ggml_free(graph.ctx);
  graph = HeadGraph{};
}

}  // namespace edgevln::stop
