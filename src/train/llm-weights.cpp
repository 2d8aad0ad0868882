#include "train/llm-weights.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cstring>

#include "ggml-alloc.h"
#include "model/tensor-encode.h"

namespace edgevln::train {

LlmWeights::LlmWeights(const GgufFile& file) : config_(read_llm_config(file)) {
  std::vector<const TensorInfo*> stored;
  for (const auto& info : file.tensors())
    if (info.name == "token_embd.weight" || info.name == "output.weight" ||
        info.name == "output_norm.weight" || info.name.rfind("blk.", 0) == 0)
      stored.push_back(&info);
  ggml_init_params params = {ggml_tensor_overhead() * (stored.size() + 1), nullptr, true};
  ctx_ = ggml_init(params);
  for (const TensorInfo* info : stored) {
    ggml_tensor* t = ggml_new_tensor(ctx_, GGML_TYPE_F32, static_cast<int>(info->shape.size()),
                                     info->shape.data());
    ggml_set_name(t, info->name.c_str());
    tensors_.push_back(t);
  }
  buffer_ = ggml_backend_alloc_ctx_tensors_from_buft(ctx_, ggml_backend_cpu_buffer_type());
  if (!buffer_) {
    ggml_free(ctx_);
    throw Error(file.path() + ": cannot allocate the F32 training copy of the LLM weights");
  }
  std::vector<uint8_t> raw;
  for (size_t i = 0; i < stored.size(); ++i) {
    const TensorInfo& info = *stored[i];
    raw.resize(info.bytes);
    file.read_tensor_data(info, raw.data());
    const int64_t row = info.shape[0];
    const auto rows = decode_rows(info.type, raw.data(), ggml_nrows(tensors_[i]), row);
    std::memcpy(tensors_[i]->data, rows.data(), rows.size() * sizeof(float));
  }
  token_embd_ = find("token_embd.weight");
  output_norm_ = find("output_norm.weight");
  output_ = ggml_get_tensor(ctx_, "output.weight");
  for (uint32_t l = 0; l < config_.n_layer; ++l) {
    auto get = [&](const char* suffix) { return find(llm_layer_tensor(l, suffix)); };
    layers_.push_back({get("attn_norm.weight"), get("attn_q.weight"), get("attn_q.bias"),
                       get("attn_k.weight"), get("attn_k.bias"), get("attn_v.weight"),
                       get("attn_v.bias"), get("attn_output.weight"), get("ffn_norm.weight"),
                       get("ffn_gate.weight"), get("ffn_up.weight"), get("ffn_down.weight")});
  }
}

LlmWeights::~LlmWeights() {
  ggml_backend_buffer_free(buffer_);
  ggml_free(ctx_);
}

ggml_tensor* LlmWeights::find(const std::string& name) const {
  ggml_tensor* t = ggml_get_tensor(ctx_, name.c_str());
  if (!t) throw Error("trainer: the LLM has no tensor '" + name + "'");
  return t;
}

}  // namespace edgevln::train
