#include "train/llm-weights.h"

#include <edgevln/edgevln.h>

namespace edgevln::train {

LlmWeights::LlmWeights(const model::GgufFile& file)
    : config_(model::read_llm_config(file)),
      tensors_(
          file,
          [](const std::string& name) {
            return name == "token_embd.weight" || name == "output.weight" ||
                   name == "output_norm.weight" || name.rfind("blk.", 0) == 0;
          },
          "LLM weights") {
  token_embd_ = find("token_embd.weight");
  output_norm_ = find("output_norm.weight");
  output_ = tensors_.find("output.weight");
  for (uint32_t l = 0; l < config_.n_layer; ++l) {
    auto get = [&](const char* suffix) { return find(model::llm_layer_tensor(l, suffix)); };
    layers_.push_back({get("attn_norm.weight"), get("attn_q.weight"), get("attn_q.bias"),
                       get("attn_k.weight"), get("attn_k.bias"), get("attn_v.weight"),
                       get("attn_v.bias"), get("attn_output.weight"), get("ffn_norm.weight"),
                       get("ffn_gate.weight"), get("ffn_up.weight"), get("ffn_down.weight")});
  }
}

ggml_tensor* LlmWeights::find(const std::string& name) const {
  ggml_tensor* t = tensors_.find(name);
  if (!t) throw Error("trainer: the LLM has no tensor '" + name + "'");
  return t;
}

}  // namespace edgevln::train
