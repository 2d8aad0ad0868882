// A stop head as ggml tensors and graphs, for training: the parameters in one CPU buffer (the
// optimizer updates them in place), and a graph over a batch of rows that computes the same
// function as the inference code (head-network.h) from the same standardised inputs, plus the
// loss. Ops ggml cannot differentiate are composed (train/differentiable-ops.h).
#pragma once

#include <map>
#include <string>
#include <vector>

#include "ggml-backend.h"
#include "ggml.h"
#include "stop/head-file.h"

namespace edgevln::stop {

class HeadParameters {
 public:
  HeadParameters(const HeadConfig& config, const HeadWeights& weights);
  ~HeadParameters();
  HeadParameters(const HeadParameters&) = delete;
  HeadParameters& operator=(const HeadParameters&) = delete;

  const HeadConfig& config() const { return config_; }
  ggml_tensor* tensor(const std::string& name) const;  // throws naming the tensor
  const std::vector<ggml_tensor*>& trainable() const { return trainable_; }
  HeadWeights weights() const;  // a copy, in head_parameters() order
  void set(const HeadWeights& weights);

 private:
  HeadConfig config_;
  ggml_context* ctx_ = nullptr;
  ggml_backend_buffer_t buffer_ = nullptr;
  std::vector<ggml_tensor*> all_;
  std::vector<ggml_tensor*> trainable_;
  std::map<std::string, ggml_tensor*> by_name_;
};

// The graph's inputs: one per input group (input_groups order), except that mlp-concat reads
// its standardised vision and instruction as one row, joined on the host (ggml's concat has
// no backward pass, and inputs need none).
std::vector<int> graph_input_widths(const HeadConfig& config);

// Inputs per row: the standardised groups (graph_input_widths), the target, the
// row's weight in the loss (1/count for real rows, 0 for padding); for LATTE the position of
// each row in its episode and the banded causal mask.
struct HeadGraph {
  ggml_context* ctx = nullptr;
  ggml_cgraph* graph = nullptr;
  std::vector<ggml_tensor*> inputs;    // [graph_input_widths()[i], rows] each
  ggml_tensor* targets = nullptr;      // [1, rows]
  ggml_tensor* row_weights = nullptr;  // [1, rows]
  ggml_tensor* positions = nullptr;    // I32 [rows], LATTE
  ggml_tensor* mask = nullptr;         // F32 [rows, rows], LATTE: 0 where row q may read row k
  ggml_tensor* ranks = nullptr;        // [1, rows]
  ggml_tensor* loss = nullptr;         // weighted sum over rows
};

HeadGraph build_head_graph(const HeadParameters& params, int rows, bool backward);
void free_head_graph(HeadGraph& graph);

}  // namespace edgevln::stop
