// GGUF reading (model::GgufFile: header, metadata, tensor table, data bounds) and the backbone
// format checks every loader runs on it (read_llm_config, read_vision_config,
// read_trained_decoding). Corpus: tiny LLM and vision files, truncated and edited ones.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "fuzz-support.h"
#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"

using namespace edgevln;

namespace {

// Every key through the accessor its type calls for, as the loaders reach them.
void read_every_key(const model::GgufFile& file) {
  gguf_context* ctx = file.raw();
  for (int64_t id = 0; id < gguf_get_n_kv(ctx); ++id) {
    const std::string key = gguf_get_key(ctx, id);
    fuzz::expect_clean([&] {
      switch (gguf_get_kv_type(ctx, id)) {
        case GGUF_TYPE_STRING:
          (void)file.get_string(key);
          break;
        case GGUF_TYPE_FLOAT32:
          (void)file.get_f32(key);
          break;
        case GGUF_TYPE_BOOL:
          (void)file.get_bool(key);
          break;
        case GGUF_TYPE_ARRAY:
          (void)file.get_array_size(key);
          (void)file.get_f32_array(key);
          break;
        default:
          (void)file.get_u32_or(key, 0);
          (void)file.get_integer(key);
          break;
      }
    });
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::quiet_backend_logs();
  const std::string& path = fuzz::input_file(data, size);
  fuzz::expect_clean([&] {
    const model::GgufFile file(path);
    read_every_key(file);
    std::vector<uint8_t> head(64), tail(64);
    for (const model::TensorInfo& tensor : file.tensors()) {
      const uint64_t n = std::min<uint64_t>(tensor.bytes, head.size());
      fuzz::expect_clean([&] { file.read_tensor_bytes(tensor, 0, n, head.data()); });
      fuzz::expect_clean([&] { file.read_tensor_bytes(tensor, tensor.bytes - n, n, tail.data()); });
    }
    fuzz::expect_clean([&] { (void)model::read_llm_config(file); });
    fuzz::expect_clean([&] { (void)model::read_vision_config(file); });
    fuzz::expect_clean([&] { (void)model::read_trained_decoding(file); });
  });
  return 0;
}
