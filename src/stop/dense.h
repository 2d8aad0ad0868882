// The FP32 arithmetic of stop-head inference: dense layers on ggml's CPU dot product (SIMD,
// the same summation order every call), LayerNorm as PyTorch computes it, activations.
#pragma once

namespace edgevln::stop {

// y[o] = bias[o] + sum_i weight[o * in + i] * x[i] for o < out (a ggml [in, out] matrix).
void linear(const float* weight, const float* bias, int in, int out, const float* x, float* y);
// y = (x - mean(x)) / sqrt(var(x) + eps) * weight + bias; y may alias x.
void layer_norm(const float* x, const float* weight, const float* bias, int n, float eps, float* y);
void relu(float* x, int n);
float sigmoid(float x);
float dot(const float* a, const float* b, int n);

}  // namespace edgevln::stop
