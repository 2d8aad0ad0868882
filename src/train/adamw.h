// AdamW on the host over ggml-computed gradients. ggml-opt keeps its moments private, and a
// checkpoint must hold them for a resumed run to match an uninterrupted one bit for bit.
// State is kept per row: a step touches only the embedding rows a sequence used, while rows
// that never had a gradient (zero moments) only decay, which is the same arithmetic.
#pragma once

#include <cstdint>
#include <vector>

#include "ggml.h"

namespace edgevln::train {

struct AdamWOptions {
  float learning_rate = 1e-3f;
  float beta1 = 0.9f, beta2 = 0.999f, eps = 1e-8f;
  float weight_decay = 0.0f;  // decoupled, on matrices only (not on norms and biases)
  float clip_norm = 0.0f;     // clip the global gradient L2 norm to this; 0 = off
};

struct ParameterState {
  ParameterState(ggml_tensor* weight, bool decay);

  ggml_tensor* weight;  // F32, contiguous
  int64_t row_length, rows;
  bool decay;
  std::vector<float> grad, m, v;
  std::vector<uint8_t> active;   // rows whose moments may be non-zero
  std::vector<uint8_t> touched;  // rows with gradient since the last step
  std::vector<int64_t> touched_rows;

  void add_row(int64_t row, const float* gradient);
  void add_all(const float* gradient);
  // After loading m and v: a row is active exactly when its second moment is non-zero (a row
  // whose v underflowed to 0 also has m = 0, so its update is the inactive one).
  void recompute_active();
};

class AdamW {
 public:
  AdamW(const std::vector<ggml_tensor*>& weights, const AdamWOptions& options);

  std::vector<ParameterState>& parameters() { return parameters_; }
  const std::vector<ParameterState>& parameters() const { return parameters_; }
  ParameterState& state_of(const ggml_tensor* weight);

  // Averages the gradients of the `sequences` accumulated since the last step, clips, updates
  // the weights and clears the gradients. Returns the gradient norm before clipping.
  double step(int sequences);
  void clear_gradients();
  bool has_gradient() const;
  int64_t steps() const { return steps_; }
  void set_steps(int64_t steps) { steps_ = steps; }

 private:
  AdamWOptions options_;
  std::vector<ParameterState> parameters_;
  int64_t steps_ = 0;
};

}  // namespace edgevln::train
