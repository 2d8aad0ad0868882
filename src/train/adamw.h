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

// The learning rate per optimizer step, as a factor of AdamWOptions::learning_rate: a linear
// warm-up over warmup_steps, then constant or a half-cosine down to final_fraction at the
// phase's last step (and constant after it). A phase is one round of a training run; the
// schedule is not in the checkpoint, the caller sets it again from the same numbers.
struct LearningRateSchedule {
  enum class Shape { Constant, Cosine };
  Shape shape = Shape::Constant;
  int64_t first_step = 0;  // optimizer steps taken before the phase began
  int64_t steps = 0;       // the phase's length in optimizer steps
  int64_t warmup_steps = 0;
  float final_fraction = 0.1f;

  // `step`: the 1-based number of the step being taken, counted over the whole run.
  float factor(int64_t step) const;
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
  // `decay` per weight: whether weight decay applies; empty: to the tensors of 2+ dimensions.
  AdamW(const std::vector<ggml_tensor*>& weights, const AdamWOptions& options,
        const std::vector<bool>& decay = {});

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
  void set_schedule(const LearningRateSchedule& schedule) { schedule_ = schedule; }

 private:
  AdamWOptions options_;
  LearningRateSchedule schedule_;
  std::vector<ParameterState> parameters_;
  int64_t steps_ = 0;
};

}  // namespace edgevln::train
