#include "train/vision-export.h"

#include "gguf.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"

namespace edgevln::train {

void export_vision(const std::string& init_path, const VisionWeights& weights,
                   const std::string& path, const std::string& provenance) {
  model::GgufFile init(init_path);
  model::GgufWriter writer(path);
  gguf_set_kv(writer.meta(), init.raw());
  gguf_remove_key(writer.meta(), "edgevln.synth.recipe");
  writer.set_string("edgevln.train.vision", provenance);
  for (const model::TensorInfo& t : init.tensors()) writer.declare_tensor(t.name, t.type, t.shape);
  writer.write_header();
  for (const model::TensorInfo& t : init.tensors()) {
    ggml_tensor* w = weights.find(t.name);
    const auto bytes = model::encode_rows(t.type, f32_data(w), ggml_nrows(w), w->ne[0]);
    writer.write_tensor(t.name, bytes.data(), bytes.size());
  }
  writer.finish();
}

}  // namespace edgevln::train
