#include "train/llm-export.h"

#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"

namespace edgevln::train {

void export_llm_gguf(const model::GgufFile& init, const LlmWeights& weights,
                     const std::string& path, const ExportOptions& options, int64_t step) {
  model::GgufWriter writer(path);
  gguf_set_kv(writer.meta(), init.raw());
  // Not the synthesizer's file any more: `edgevln synth` must not take it for its own output.
  gguf_remove_key(writer.meta(), "edgevln.synth.recipe");
  gguf_set_val_i64(writer.meta(), "edgevln.train.step", step);
  model::write_trained_decoding(writer, options.decoding.constrain_to_actions,
                                options.decoding.min_chunk_actions,
                                options.decoding.max_chunk_actions);
  auto type_of = [&](const ggml_tensor* t) {
    if (t == weights.token_embd()) return options.embedding_type;
    return ggml_n_dims(t) >= 2 ? options.weight_type : GGML_TYPE_F32;
  };
  for (ggml_tensor* t : weights.tensors())
    writer.declare_tensor(t->name, type_of(t), {t->ne, t->ne + ggml_n_dims(t)});
  writer.write_header();
  for (ggml_tensor* t : weights.tensors()) {
    const auto bytes =
        model::encode_rows(type_of(t), static_cast<const float*>(t->data), ggml_nrows(t), t->ne[0]);
    writer.write_tensor(t->name, bytes.data(), bytes.size());
  }
  writer.finish();
}

}  // namespace edgevln::train
