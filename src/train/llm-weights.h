// The trainable copy of a Qwen2 LLM GGUF: every tensor as F32 in one ggml CPU buffer, so the
// training graph reads the weights in place and the optimizer updates them in place.
#pragma once

#include <string>
#include <vector>

#include "ggml.h"
#include "model/backbone-format.h"
#include "train/f32-tensors.h"

namespace edgevln::train {

struct LayerWeights {
  ggml_tensor *attn_norm, *wq, *bq, *wk, *bk, *wv, *bv, *wo;
  ggml_tensor *ffn_norm, *ffn_gate, *ffn_up, *ffn_down;
};

class LlmWeights {
 public:
  // Dequantizes whatever types the file holds (F16, BF16, quantized) to F32.
  explicit LlmWeights(const model::GgufFile& file);

  const model::LlmConfig& config() const { return config_; }
  bool tied_output() const { return output_ == nullptr; }

  ggml_tensor* token_embd() const { return token_embd_; }
  ggml_tensor* output() const { return output_ ? output_ : token_embd_; }  // the lm_head matrix
  ggml_tensor* output_norm() const { return output_norm_; }
  const std::vector<LayerWeights>& layers() const { return layers_; }
  // Every stored tensor (output.weight only when untied), in the init file's order.
  const std::vector<ggml_tensor*>& tensors() const { return tensors_.all(); }
  ggml_tensor* find(const std::string& name) const;  // throws naming the tensor

 private:
  model::LlmConfig config_;
  F32Tensors tensors_;
  ggml_tensor *token_embd_ = nullptr, *output_ = nullptr, *output_norm_ = nullptr;
  std::vector<LayerWeights> layers_;
};

}  // namespace edgevln::train
