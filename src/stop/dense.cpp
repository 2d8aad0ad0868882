#include "stop/dense.h"

#include <cmath>

#include "ggml-cpu.h"

namespace edgevln::stop {

float dot(const float* a, const float* b, int n) {
  static const ggml_vec_dot_t vec_dot = ggml_get_type_traits_cpu(GGML_TYPE_F32)->vec_dot;
  float s = 0;
  vec_dot(n, &s, 0, a, 0, b, 0, 1);
  return s;
}

void linear(const float* weight, const float* bias, int in, int out, const float* x, float* y) {
  for (int o = 0; o < out; ++o) y[o] = bias[o] + dot(weight + static_cast<long>(o) * in, x, in);
}

void layer_norm(const float* x, const float* weight, const float* bias, int n, float eps,
                float* y) {
  double sum = 0;
  for (int i = 0; i < n; ++i) sum += x[i];
  const auto mean = static_cast<float>(sum / n);
  double squares = 0;
  for (int i = 0; i < n; ++i) squares += double(x[i] - mean) * double(x[i] - mean);
  const auto inv = static_cast<float>(1.0 / std::sqrt(squares / n + double(eps)));
  for (int i = 0; i < n; ++i) y[i] = (x[i] - mean) * inv * weight[i] + bias[i];
}

void relu(float* x, int n) {
  for (int i = 0; i < n; ++i) x[i] = x[i] > 0 ? x[i] : 0.0f;
}

float sigmoid(float x) {
  return 1.0f / (1.0f + std::exp(-x));
}

}  // namespace edgevln::stop
