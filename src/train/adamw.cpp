#include "train/adamw.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>

namespace edgevln::train {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

ParameterState::ParameterState(ggml_tensor* w, bool decay_)
    : weight(w), row_length(w->ne[0]), rows(ggml_nrows(w)), decay(decay_) {
  const auto n = static_cast<size_t>(ggml_nelements(w));
  grad.assign(n, 0.0f);
  m.assign(n, 0.0f);
  v.assign(n, 0.0f);
  active.assign(static_cast<size_t>(rows), 0);
  touched.assign(static_cast<size_t>(rows), 0);
}

void ParameterState::add_row(int64_t row, const float* gradient) {
  float* g = grad.data() + row * row_length;
  for (int64_t i = 0; i < row_length; ++i) g[i] += gradient[i];
  if (!touched[static_cast<size_t>(row)]) {
    touched[static_cast<size_t>(row)] = 1;
    touched_rows.push_back(row);
  }
}

void ParameterState::add_all(const float* gradient) {
  for (int64_t r = 0; r < rows; ++r) add_row(r, gradient + r * row_length);
}

void ParameterState::recompute_active() {
  for (int64_t r = 0; r < rows; ++r) {
    const float* row = v.data() + r * row_length;
    active[static_cast<size_t>(r)] =
        std::any_of(row, row + row_length, [](float x) { return x != 0; });
  }
}

AdamW::AdamW(const std::vector<ggml_tensor*>& weights, const AdamWOptions& options,
             const std::vector<bool>& decay)
    : options_(options) {
  if (!decay.empty() && decay.size() != weights.size())
    throw Error("trainer: " + std::to_string(decay.size()) + " weight-decay flags for " +
                std::to_string(weights.size()) + " weights");
  for (size_t i = 0; i < weights.size(); ++i)
    parameters_.emplace_back(weights[i], decay.empty() ? ggml_n_dims(weights[i]) >= 2 : decay[i]);
}

ParameterState& AdamW::state_of(const ggml_tensor* weight) {
  for (auto& p : parameters_)
    if (p.weight == weight) return p;
  throw Error(std::string("trainer: no optimizer state for tensor '") + weight->name + "'");
}

bool AdamW::has_gradient() const {
  for (const auto& p : parameters_)
    if (!p.touched_rows.empty()) return true;
  return false;
}

void AdamW::clear_gradients() {
  for (auto& p : parameters_) {
    for (int64_t r : p.touched_rows) {
      std::fill_n(p.grad.begin() + r * p.row_length, p.row_length, 0.0f);
      p.touched[static_cast<size_t>(r)] = 0;
    }
    p.touched_rows.clear();
  }
}

float LearningRateSchedule::factor(int64_t step) const {
  const int64_t k = step - first_step;
  float f = 1.0f;
  if (warmup_steps > 0 && k < warmup_steps)
    f = static_cast<float>(std::max<int64_t>(k, 1)) / static_cast<float>(warmup_steps);
  if (shape == Shape::Cosine && steps > warmup_steps) {
    const double progress = std::clamp(
        static_cast<double>(k - warmup_steps) / static_cast<double>(steps - warmup_steps), 0.0,
        1.0);
    f *= final_fraction +
         (1.0f - final_fraction) * static_cast<float>(0.5 * (1.0 + std::cos(kPi * progress)));
  }
  return f;
}

double AdamW::step(int sequences) {
  // Rows in ascending order: the arithmetic must not depend on the order sequences used them.
  double sum_squares = 0;
  for (auto& p : parameters_) {
    std::sort(p.touched_rows.begin(), p.touched_rows.end());
    for (int64_t r : p.touched_rows) {
      const float* g = p.grad.data() + r * p.row_length;
      for (int64_t i = 0; i < p.row_length; ++i) sum_squares += double(g[i]) * double(g[i]);
    }
  }
  const double norm = std::sqrt(sum_squares) / sequences;
  double scale = 1.0 / sequences;
  if (options_.clip_norm > 0 && norm > options_.clip_norm) scale *= options_.clip_norm / norm;
  ++steps_;
  const auto t = static_cast<double>(steps_);
  const auto bc1 = static_cast<float>(1.0 - std::pow(double(options_.beta1), t));
  const auto bc2 = static_cast<float>(1.0 - std::pow(double(options_.beta2), t));
  const float b1 = options_.beta1, b2 = options_.beta2,
              lr = options_.learning_rate * schedule_.factor(steps_);
  const auto g_scale = static_cast<float>(scale);
  for (auto& p : parameters_) {
    const float wd = p.decay ? options_.weight_decay : 0.0f;
    float* w = static_cast<float*>(p.weight->data);
    for (int64_t r = 0; r < p.rows; ++r) {
      const auto ri = static_cast<size_t>(r);
      const bool update = p.touched[ri] || p.active[ri];
      if (!update && wd == 0.0f) continue;
      const int64_t begin = r * p.row_length, end = begin + p.row_length;
      if (!update) {
        for (int64_t i = begin; i < end; ++i) w[i] -= lr * (wd * w[i]);
        continue;
      }
      for (int64_t i = begin; i < end; ++i) {
        const float g = p.grad[static_cast<size_t>(i)] * g_scale;
        float& m = p.m[static_cast<size_t>(i)];
        float& v = p.v[static_cast<size_t>(i)];
        m = b1 * m + (1.0f - b1) * g;
        v = b2 * v + (1.0f - b2) * g * g;
        const float m_hat = m / bc1, v_hat = v / bc2;
        w[i] -= lr * (wd * w[i] + m_hat / (std::sqrt(v_hat) + options_.eps));
      }
      p.active[ri] = 1;
    }
  }
  clear_gradients();
  return norm;
}

}  // namespace edgevln::train
