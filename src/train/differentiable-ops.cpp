#include "train/differentiable-ops.h"

#include <edgevln/edgevln.h>

#include <cmath>

namespace edgevln::train {

// RMSNorm of the centred row equals (x - mean) / sqrt(var + eps). The mean is sum_rows / n:
// ggml's backward of ggml_mean handles a scalar result only.
ggml_tensor* layer_norm(ggml_context* ctx, ggml_tensor* x, ggml_tensor* w, ggml_tensor* b,
                        float eps) {
  const float inv = -1.0f / static_cast<float>(x->ne[0]);
  ggml_tensor* centred = ggml_add(ctx, x, ggml_scale(ctx, ggml_sum_rows(ctx, x), inv));
  return ggml_add(ctx, ggml_mul(ctx, ggml_rms_norm(ctx, centred, eps), w), b);
}

ggml_tensor* permuted(ggml_context* ctx, ggml_tensor* t, int a0, int a1, int a2, int a3) {
  ggml_tensor* same = ggml_reshape_4d(ctx, t, t->ne[0], t->ne[1], t->ne[2], t->ne[3]);
  return ggml_cont(ctx, ggml_permute(ctx, same, a0, a1, a2, a3));
}

ggml_tensor* sigmoid(ggml_context* ctx, ggml_tensor* x) {
  return ggml_exp(ctx, ggml_sub(ctx, x, ggml_softplus(ctx, x)));
}

namespace {

// erf(y) = sgn(y) (1 - t (a1 + t (a2 + t (a3 + t (a4 + t a5)))) exp(-y^2)), t = 1 / (1 + p|y|).
ggml_tensor* erf(ggml_context* ctx, ggml_tensor* y) {
  constexpr float p = 0.3275911f;
  constexpr float a[] = {0.254829592f, -0.284496736f, 1.421413741f, -1.453152027f, 1.061405429f};
  ggml_tensor* t = ggml_exp(
      ctx, ggml_scale(ctx, ggml_log(ctx, ggml_scale_bias(ctx, ggml_abs(ctx, y), p, 1.0f)), -1.0f));
  ggml_tensor* poly = ggml_scale(ctx, t, a[4]);
  for (int k = 3; k >= 0; --k) poly = ggml_mul(ctx, t, ggml_scale_bias(ctx, poly, 1.0f, a[k]));
  ggml_tensor* tail = ggml_mul(ctx, poly, ggml_exp(ctx, ggml_scale(ctx, ggml_sqr(ctx, y), -1.0f)));
  return ggml_mul(ctx, ggml_sgn(ctx, y), ggml_scale_bias(ctx, tail, -1.0f, 1.0f));
}

}  // namespace

ggml_tensor* gelu(ggml_context* ctx, ggml_tensor* x, const std::string& form) {
  if (form == "erf") {  // x (1 + erf(x / sqrt 2)) / 2
    ggml_tensor* e = erf(ctx, ggml_scale(ctx, x, 1.0f / std::sqrt(2.0f)));
    return ggml_mul(ctx, x, ggml_scale_bias(ctx, e, 0.5f, 0.5f));
  }
  if (form != "tanh") throw Error("GELU form '" + form + "': expected tanh or erf");
  // x (1 + tanh(z)) / 2 = x sigmoid(2z), z = sqrt(2/pi) (x + 0.044715 x^3)
  const float c = 2.0f * std::sqrt(2.0f / static_cast<float>(M_PI));
  ggml_tensor* cubic = ggml_mul(ctx, x, ggml_scale_bias(ctx, ggml_sqr(ctx, x), 0.044715f, 1.0f));
  return ggml_mul(ctx, x, sigmoid(ctx, ggml_scale(ctx, cubic, c)));
}

}  // namespace edgevln::train
