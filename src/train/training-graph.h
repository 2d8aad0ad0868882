// The Qwen2 forward of one whole sequence as a ggml graph that mirrors llama.cpp's qwen2 graph
// op for op (src/models/qwen2.cpp with exact attention), plus the cross-entropy loss at the
// label rows, so that its backward trains exactly the network llama.cpp later runs.
#pragma once

#include <cstdint>
#include <vector>

#include "ggml.h"
#include "train/llm-weights.h"

namespace edgevln::train {

struct GraphShape {
  int positions = 0;
  int labels = 0;
  int candidates = 0;  // 0 = the whole vocabulary: logits straight from the output matrix
  int tap_layer = -1;  // Hugging Face hidden_states index to expose (1..n_layer), -1 = none
  bool backward = false;
};

// Tensors the caller fills after allocation (inputs) and reads after compute (outputs).
struct SequenceGraph {
  ggml_context* ctx = nullptr;
  ggml_cgraph* graph = nullptr;
  ggml_tensor* input_rows = nullptr;   // [n_embd, positions]: token_embd rows or image rows
  ggml_tensor* positions = nullptr;    // I32 [positions]
  ggml_tensor* mask = nullptr;         // F32 [positions, positions], causal 0 / -inf
  ggml_tensor* label_rows = nullptr;   // I32 [labels]
  ggml_tensor* output_rows = nullptr;  // [n_embd, candidates] gathered lm_head rows, or null
  ggml_tensor* targets = nullptr;      // F32 one-hot [columns, labels]
  ggml_tensor* logits = nullptr;       // [columns, labels]
  ggml_tensor* loss = nullptr;         // mean cross-entropy over the label rows
  ggml_tensor* tap = nullptr;          // [n_embd, positions] residual stream, when asked
};

// Builds the graph in a fresh no_alloc context (free it with free_sequence_graph). With
// `backward`, input_rows, output_rows and every weight are parameters and the graph also
// holds their gradients (ggml_graph_get_grad), marked as outputs.
SequenceGraph build_sequence_graph(const LlmWeights& weights, const GraphShape& shape);

// A fresh no_alloc context with room for `nodes` tensors and one graph of `nodes` nodes, with
// gradients when `backward`: `graph` lives in `ctx`.
struct GraphContext {
  ggml_context* ctx = nullptr;
  ggml_cgraph* graph = nullptr;
};
GraphContext new_graph_context(size_t nodes, bool backward);
// A named input tensor of a graph: 1-D when ne1 is 0, 2-D when ne2 is 0.
ggml_tensor* new_input(ggml_context* ctx, ggml_type type, int64_t ne0, int64_t ne1, int64_t ne2,
                       const char* name);

// Ends a graph at `loss` (marked as output): its forward and, with `backward`, the backward
// pass, with the gradients of `with_grads` marked as outputs so the allocator keeps them.
void expand_loss(ggml_context* ctx, ggml_cgraph* graph, ggml_tensor* loss, bool backward,
                 const std::vector<ggml_tensor*>& with_grads);
void free_sequence_graph(SequenceGraph& graph);

}  // namespace edgevln::train
