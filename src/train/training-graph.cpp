#include "train/training-graph.h"

#include <cmath>

namespace edgevln::train {

namespace {

constexpr size_t kGraphNodes = 16384;

// llama.cpp's build_norm(LLM_NORM_RMS): normalise, then scale by the weight.
ggml_tensor* rms_norm(ggml_context* ctx, ggml_tensor* x, ggml_tensor* weight, float eps) {
  return ggml_mul(ctx, ggml_rms_norm(ctx, x, eps), weight);
}

// llama.cpp's default RoPE for qwen2: NEOX over the whole head, no scaling, no YaRN.
ggml_tensor* rope(ggml_context* ctx, ggml_tensor* x, ggml_tensor* positions,
                  const model::LlmConfig& c) {
  const int head_dim = static_cast<int>(c.n_embd / c.n_head);
  return ggml_rope_ext(ctx, x, positions, nullptr, head_dim, GGML_ROPE_TYPE_NEOX,
                       static_cast<int>(c.n_ctx_train), c.rope_theta, 1.0f, 0.0f, 1.0f, 0.0f, 0.0f);
}

// build_attn_mha without flash attention: softmax(K^T Q * scale + mask), then V; K and V heads
// are shared by n_head / n_head_kv query heads through mul_mat's broadcast (GQA).
ggml_tensor* attention(ggml_context* ctx, const LayerWeights& w, ggml_tensor* x,
                       const SequenceGraph& g, const model::LlmConfig& c, int n) {
  const int64_t head_dim = c.n_embd / c.n_head;
  ggml_tensor* q = ggml_add(ctx, ggml_mul_mat(ctx, w.wq, x), w.bq);
  ggml_tensor* k = ggml_add(ctx, ggml_mul_mat(ctx, w.wk, x), w.bk);
  ggml_tensor* v = ggml_add(ctx, ggml_mul_mat(ctx, w.wv, x), w.bv);
  q = rope(ctx, ggml_reshape_3d(ctx, q, head_dim, c.n_head, n), g.positions, c);
  k = rope(ctx, ggml_reshape_3d(ctx, k, head_dim, c.n_head_kv, n), g.positions, c);
  v = ggml_reshape_3d(ctx, v, head_dim, c.n_head_kv, n);
  q = ggml_cont(ctx, ggml_permute(ctx, q, 0, 2, 1, 3));                 // [head_dim, n, n_head]
  k = ggml_cont(ctx, ggml_permute(ctx, k, 0, 2, 1, 3));                 // [head_dim, n, n_head_kv]
  ggml_tensor* v_t = ggml_cont(ctx, ggml_permute(ctx, v, 1, 2, 0, 3));  // [n, head_dim, kv]
  ggml_tensor* kq = ggml_mul_mat(ctx, k, q);                            // [n_kv, n, n_head]
  kq = ggml_soft_max_ext(ctx, kq, g.mask, 1.0f / std::sqrt(static_cast<float>(head_dim)), 0.0f);
  ggml_tensor* kqv = ggml_mul_mat(ctx, v_t, kq);  // [head_dim, n, n_head]
  ggml_tensor* merged = ggml_cont_2d(ctx, ggml_permute(ctx, kqv, 0, 2, 1, 3), c.n_embd, n);
  return ggml_mul_mat(ctx, w.wo, merged);
}

ggml_tensor* feed_forward(ggml_context* ctx, const LayerWeights& w, ggml_tensor* x) {
  ggml_tensor* gate = ggml_mul_mat(ctx, w.ffn_gate, x);
  ggml_tensor* up = ggml_mul_mat(ctx, w.ffn_up, x);
  return ggml_mul_mat(ctx, w.ffn_down, ggml_swiglu_split(ctx, gate, up));
}

}  // namespace

SequenceGraph build_sequence_graph(const LlmWeights& weights, const GraphShape& shape) {
  const model::LlmConfig& c = weights.config();
  const int n = shape.positions;
  SequenceGraph g;
  const GraphContext fresh = new_graph_context(kGraphNodes, shape.backward);
  g.ctx = fresh.ctx;
  g.graph = fresh.graph;
  ggml_context* ctx = g.ctx;

  g.input_rows = new_input(ctx, GGML_TYPE_F32, c.n_embd, n, 0, "input_rows");
  g.positions = new_input(ctx, GGML_TYPE_I32, n, 0, 0, "positions");
  g.mask = new_input(ctx, GGML_TYPE_F32, n, n, 0, "causal_mask");
  g.label_rows = new_input(ctx, GGML_TYPE_I32, shape.labels, 0, 0, "label_rows");
  ggml_tensor* lm_head = weights.output();
  if (shape.candidates > 0) {
    g.output_rows = new_input(ctx, GGML_TYPE_F32, c.n_embd, shape.candidates, 0, "output_rows");
    lm_head = g.output_rows;
  }
  const int64_t columns = lm_head->ne[1];
  g.targets = new_input(ctx, GGML_TYPE_F32, columns, shape.labels, 0, "targets");
  if (shape.backward) {
    ggml_set_param(g.input_rows);
    if (g.output_rows) ggml_set_param(g.output_rows);
    for (ggml_tensor* t : weights.tensors()) ggml_set_param(t);
  }

  ggml_tensor* cur = g.input_rows;
  for (size_t l = 0; l < weights.layers().size(); ++l) {
    const LayerWeights& w = weights.layers()[l];
    ggml_tensor* attn = attention(ctx, w, rms_norm(ctx, cur, w.attn_norm, c.rms_eps), g, c, n);
    ggml_tensor* ffn_inp = ggml_add(ctx, attn, cur);
    ggml_tensor* ffn = feed_forward(ctx, w, rms_norm(ctx, ffn_inp, w.ffn_norm, c.rms_eps));
    cur = ggml_add(ctx, ffn, ffn_inp);
    ggml_format_name(cur, "l_out-%d", static_cast<int>(l));
    if (shape.tap_layer == static_cast<int>(l) + 1) {
      g.tap = cur;
      ggml_set_output(g.tap);
      ggml_build_forward_expand(g.graph, g.tap);
    }
  }
  // Only the label rows reach the lm_head, as llama.cpp keeps only the rows asked for.
  cur = ggml_get_rows(ctx, cur, g.label_rows);
  cur = rms_norm(ctx, cur, weights.output_norm(), c.rms_eps);
  g.logits = ggml_mul_mat(ctx, lm_head, cur);
  ggml_set_output(g.logits);
  g.loss = ggml_cross_entropy_loss(ctx, g.logits, g.targets);
  std::vector<ggml_tensor*> with_grads = weights.tensors();
  with_grads.push_back(g.input_rows);
  if (g.output_rows) with_grads.push_back(g.output_rows);
  expand_loss(ctx, g.graph, g.loss, shape.backward, with_grads);
  return g;
}

GraphContext new_graph_context(size_t nodes, bool backward) {
  ggml_init_params params = {
      ggml_tensor_overhead() * nodes + ggml_graph_overhead_custom(nodes, true), nullptr, true};
  GraphContext fresh;
  fresh.ctx = ggml_init(params);
  fresh.graph = ggml_new_graph_custom(fresh.ctx, nodes, backward);
  return fresh;
}

ggml_tensor* new_input(ggml_context* ctx, ggml_type type, int64_t ne0, int64_t ne1, int64_t ne2,
                       const char* name) {
  ggml_tensor* t = ne2 > 0   ? ggml_new_tensor_3d(ctx, type, ne0, ne1, ne2)
                   : ne1 > 0 ? ggml_new_tensor_2d(ctx, type, ne0, ne1)
                             : ggml_new_tensor_1d(ctx, type, ne0);
  ggml_set_name(t, name);
  ggml_set_input(t);
  return t;
}

void expand_loss(ggml_context* ctx, ggml_cgraph* graph, ggml_tensor* loss, bool backward,
                 const std::vector<ggml_tensor*>& with_grads) {
  ggml_set_output(loss);
  ggml_build_forward_expand(graph, loss);
  if (!backward) return;
  ggml_set_loss(loss);
  ggml_build_backward_expand(ctx, graph, nullptr);
  for (ggml_tensor* t : with_grads)
    if (ggml_tensor* grad = ggml_graph_get_grad(graph, t)) ggml_set_output(grad);
}

void free_sequence_graph(SequenceGraph& graph) {
  ggml_free(graph.ctx);
  graph = SequenceGraph{};
}

}  // namespace edgevln::train
