// Functions the inference graphs compute with ops that ggml's backward pass lacks (ggml_norm,
// sigmoid, tanh, erf), composed from ops that have one, so that a training graph computes the
// same function and can be differentiated.
#pragma once

#include <string>

#include "ggml.h"

namespace edgevln::train {

// nn.LayerNorm over each row (ne0), with gain `w` and bias `b` broadcast over the rows.
ggml_tensor* layer_norm(ggml_context* ctx, ggml_tensor* x, ggml_tensor* w, ggml_tensor* b,
                        float eps);
// 1 / (1 + exp(-x)) as exp(x - softplus(x)).
ggml_tensor* sigmoid(ggml_context* ctx, ggml_tensor* x);
// cont(permute(t)) whose gradient reaches `t` contiguous: a permute's backward is a permuted
// view, which the broadcast backward of an add (repeat_back) cannot read; a reshape's
// backward makes it contiguous.
ggml_tensor* permuted(ggml_context* ctx, ggml_tensor* t, int a0, int a1, int a2, int a3);
// GELU in a vision file's form: "tanh" (gelu_pytorch_tanh) or "erf" (nn.GELU()); the erf is
// Abramowitz & Stegun 7.1.26 (absolute error below 1.5e-7).
ggml_tensor* gelu(ggml_context* ctx, ggml_tensor* x, const std::string& form);

}  // namespace edgevln::train
